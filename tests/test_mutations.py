"""Every deliberate bug in tests/mutations/mutations.toml fails the default suite (slow: runs
pytest on a mutated copy per bug; ``python tests/mutations/run.py`` does the same by hand)."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("lfsim_mutations", Path(__file__).parent / "mutations" / "run.py")
mutations = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mutations)


@pytest.mark.slow
@pytest.mark.parametrize("mutation", mutations.load(), ids=lambda m: m["id"])
def test_mutation_is_caught(mutation):
    caught, last = mutations.run_one(mutation)
    assert caught, f"mutation {mutation['id']} ({mutation['why']}) survived: {last}"


def test_mutation_list_still_applies(tmp_path):
    """Every mutation's text is still in its file exactly once (cheap; keeps the list current)."""
    root = Path(__file__).resolve().parent.parent
    for m in mutations.load():
        text = (root / m["file"]).read_text(encoding="utf-8")
        assert text.count(m["old"]) == 1, f"{m['id']}: {m['old']!r} not found once in {m['file']}"
        for t in m.get("tests", []):
            assert (root / t).is_file(), f"{m['id']}: test file {t} missing"
