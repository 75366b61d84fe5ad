"""Checks shared by the subcommands that read and write files, run before any work is done.

:func:`check_outputs` refuses an output that would overwrite one of the command's inputs
(the same file after resolving symlinks and hard links), two outputs that are the same file,
and outputs that cannot be written (a folder, a parent that is a file, a read-only folder), so
a command fails in one line *before* it renders, factorizes or writes anything.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["check_outputs", "same_file"]


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` name the same file (symlinks and hard links resolved).

    Existing files are compared by device and inode (:func:`os.path.samefile`); otherwise the
    fully resolved absolute paths are compared.
    """
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _writable_target(flag: str, path: Path) -> None:
    """ValueError unless ``path`` can be created or replaced by a temp-file-then-rename write."""
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; give a file name (e.g. {path / 'out'}{_suffix(flag)})")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{flag} {path}: the file exists and is read-only")
    # the nearest existing ancestor must be a writable folder (missing folders are created)
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: the folder {parent} is not writable")


def _suffix(flag: str) -> str:
    return ".json" if flag in ("--metrics", "--json") else ".exr"


def check_outputs(inputs: dict, outputs: dict) -> None:
    """Refuse outputs that would overwrite an input, collide, or cannot be written.

    Parameters
    ----------
    inputs : dict
        ``{flag or metavar: path}`` of the files the command reads, e.g.
        ``{"VIEWS": "views.exr", "--init": None}``; None entries are skipped.
    outputs : dict
        ``{flag: path}`` of the files the command writes, e.g. ``{"--out": "m.exr",
        "--metrics": None}``; None entries are skipped.

    Raises
    ------
    ValueError
        One line naming both flags and the path, e.g. ``--out views.exr is the input VIEWS
        (views.exr): refusing to overwrite an input; choose another --out``.
    """
    ins = [(k, Path(v)) for k, v in inputs.items() if v is not None]
    outs = [(k, Path(v)) for k, v in outputs.items() if v is not None]
    for flag, out in outs:
        for name, inp in ins:
            if same_file(out, inp):
                raise ValueError(f"{flag} {out} is the input {name} ({inp}): refusing to overwrite an input; "
                                 f"choose another {flag}")
    for i, (fa, a) in enumerate(outs):
        for fb, b in outs[i + 1:]:
            if same_file(a, b):
                raise ValueError(f"{fa} {a} and {fb} {b} are the same file; give them different names")
    for flag, out in outs:
        _writable_target(flag, out)
