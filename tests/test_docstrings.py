"""The ``Examples:`` of every docstring in the packages run and print what they show."""

from __future__ import annotations

import doctest
import importlib
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted(
    ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
    for package in ("effcov", "trainers")
    for p in (ROOT / package).rglob("*.py")
)


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_of_a_module_hold(name, tmp_path, monkeypatch):
    # the examples' temporary folders (tempfile.mkdtemp) go under pytest's, which it cleans up
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name):
        runner.run(test)
    results = runner.summarize(verbose=False)
    assert results.failed == 0, f"{results.failed} of {results.attempted} examples of {name} fail"


def test_the_modules_hold_examples():
    examples = 0
    for name in ("effcov.geometry", "effcov.observations", "trainers.timing"):
        tests = doctest.DocTestFinder().find(importlib.import_module(name), name)
        examples += sum(len(t.examples) for t in tests)
    assert examples >= 10
