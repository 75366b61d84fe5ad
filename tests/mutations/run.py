"""Apply each deliberate bug of ``mutations.toml`` to a scratch copy and check the tests fail.

Usage: ``python tests/mutations/run.py [--full] [ID ...]``. The repository itself is never
modified: the tracked and untracked-but-not-ignored files are copied to a temporary folder, one
mutation is applied there, and pytest runs against that copy (``PYTHONPATH`` points at it).
Exit status 0 when every selected mutation is caught, 1 when one survives, 2 when a mutation no
longer applies (its ``old`` text is not found exactly once: update the list with the code).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
LIST = HERE / "mutations.toml"


def load(ids=None) -> list[dict]:
    """The mutations of ``mutations.toml`` (those named by ``ids``, else all)."""
    muts = tomllib.loads(LIST.read_text(encoding="utf-8"))["mutation"]
    if ids:
        known = {m["id"] for m in muts}
        bad = [i for i in ids if i not in known]
        if bad:
            raise SystemExit(f"run.py: unknown mutation(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
        muts = [m for m in muts if m["id"] in ids]
    return muts


def _copy_repo(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)


def apply(m: dict, tree: Path) -> None:
    """Apply mutation ``m`` inside ``tree``; ValueError if its ``old`` text is not there once."""
    path = tree / m["file"]
    text = path.read_text(encoding="utf-8")
    n = text.count(m["old"])
    if n != 1:
        raise ValueError(f"mutation {m['id']}: {m['old']!r} occurs {n} times in {m['file']} (expected once)")
    path.write_text(text.replace(m["old"], m["new"]), encoding="utf-8")


def run_one(m: dict, *, full: bool = False, python: str = sys.executable) -> tuple[bool, str]:
    """``(caught, summary)`` for one mutation: pytest on a mutated scratch copy."""
    with tempfile.TemporaryDirectory(prefix=f"lfsim-mut-{m['id']}-") as tmp:
        tree = Path(tmp)
        _copy_repo(tree)
        apply(m, tree)
        targets = [] if full else list(m.get("tests", []))
        env = dict(os.environ, PYTHONPATH=str(tree), LFSIM_CACHE=str(tree / ".cache"))
        proc = subprocess.run([python, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *targets],
                              cwd=tree, env=env, capture_output=True, text=True)
        last = (proc.stdout.strip().splitlines() or [""])[-1]
        return proc.returncode == 1, last


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ids", nargs="*", help="mutation ids (default: all)")
    ap.add_argument("--full", action="store_true", help="run the whole default suite, not the listed tests")
    args = ap.parse_args(argv)
    survived = 0
    for m in load(args.ids):
        try:
            caught, last = run_one(m, full=args.full)
        except ValueError as exc:
            print(f"STALE   {exc}")
            return 2
        survived += not caught
        print(f"{'caught ' if caught else 'SURVIVED'} {m['id']:38s} {last}")
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
