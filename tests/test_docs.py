"""The examples in the docstrings run and print what they say (every module of the package)."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "wmrsim"
MODULES = sorted(
    ".".join(p.relative_to(SRC.parent).with_suffix("").parts).removesuffix(".__init__")
    for p in SRC.rglob("*.py"))


def _has_examples(name: str) -> bool:
    return ">>>" in (SRC.parent / (name.replace(".", "/") + ".py")).read_text(encoding="utf-8") \
        if (SRC.parent / (name.replace(".", "/") + ".py")).exists() else False


@pytest.mark.slow
@pytest.mark.parametrize("name", [m for m in MODULES if _has_examples(m)])
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False)
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples failed in {name}"
