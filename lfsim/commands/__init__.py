"""One module per ``lfsim`` subcommand (see :mod:`lfsim.cli`)."""
