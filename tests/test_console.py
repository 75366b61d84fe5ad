"""The CLI's one-line errors and warnings, and the memory guard (lfsim/_console.py, _memory.py)."""

import warnings

import pytest

from lfsim import _memory, cli
from lfsim._console import LfsimWarning, install_cli_warnings, warn


def test_memory_guard_names_request_and_sizes(monkeypatch):
    monkeypatch.setenv("LFSIM_MEMORY_LIMIT_BYTES", str(10 * 2**30))        # 10 GiB free
    _memory.check_allocation(7 * 2**30, "small")                           # 7 GiB < 0.8 · 10 GiB
    with pytest.raises(ValueError, match=r"^--rank 20000 needs about 9 GiB of memory, more than the 8 GiB"):
        _memory.check_allocation(9 * 2**30, "--rank 20000")
    monkeypatch.setenv("LFSIM_MEMORY_LIMIT_BYTES", "lots")
    with pytest.raises(ValueError, match="LFSIM_MEMORY_LIMIT_BYTES"):
        _memory.available_bytes()


def test_format_bytes_by_hand():
    assert _memory.format_bytes(512) == "512 B"
    assert _memory.format_bytes(1536) == "1.5 KiB"
    assert _memory.format_bytes(644 * 2**30) == "644 GiB"


def test_cli_warning_is_one_line(capsys):
    install_cli_warnings("render")
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        install_cli_warnings("render")
        warn("scene has no emitter:\nthe views are black")
    err = capsys.readouterr().err
    assert err == "lfsim render: warning: scene has no emitter: the views are black\n"


def test_internal_error_is_one_line_without_traceback(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("drjit exploded\n  at line 3")

    monkeypatch.setattr("lfsim.commands.cache.run", boom)
    monkeypatch.delenv("LFSIM_TRACEBACK", raising=False)
    assert cli.main(["cache", "--info"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("lfsim cache: internal error: RuntimeError: drjit exploded at line 3")
    monkeypatch.setenv("LFSIM_TRACEBACK", "1")
    with pytest.raises(RuntimeError):
        cli.main(["cache", "--info"])


def test_lfsim_warning_is_a_user_warning():
    with pytest.warns(LfsimWarning, match="clips"):
        warn("beta clips")
    assert issubclass(LfsimWarning, UserWarning)


def test_closed_pipe_is_silent():
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "lfsim", "figures", "--list"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()                      # the reader is gone before lfsim writes (like `| head`)
    with proc.stderr:
        err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 141) and err == "", err


@pytest.mark.parametrize("argv", [["render", "plane", "--views", "0x3", "--out", "x.exr"], ["render"], ["bogus"],
                                  ["factorize", "v.exr", "--rank", "two"]])
def test_argument_errors_are_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "usage:" not in err, err
    assert err.startswith("lfsim") and ": error: " in err and "--help)" in err
