"""Every parameter file in examples/ validates against the installed components."""

from pathlib import Path

import pytest

from flecsph.core.config import load_config

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.par"))


def test_there_is_an_example_for_every_builtin_generator():
    from flecsph.plugins.generators import BUILTIN_GENERATORS

    kinds = {load_config(p).generator.kind for p in EXAMPLES if load_config(p).generator}
    assert {g.name for g in BUILTIN_GENERATORS} <= kinds


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_validates(path):
    cfg = load_config(path)
    assert cfg.output.prefix  # every example names its output
