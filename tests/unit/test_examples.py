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


GENERATED = [p for p in EXAMPLES
             if "star1_file" not in p.read_text() and "initial_data" not in p.read_text()]


@pytest.mark.parametrize("path", GENERATED, ids=[p.stem for p in GENERATED])
def test_example_initial_data_fits_its_box(path):
    """Each example's generator accepts its parameters, and no smoothing length
    reaches half a periodic box length (a particle would meet its own images)."""
    import numpy as np

    from flecsph.drivers.hydro import initial_particles

    cfg = load_config(path)
    particles, box = initial_particles(cfg)
    assert particles.n > 0 and np.all(np.isfinite(particles.x))
    periodic = [cfg.boundary.periodic_x, cfg.boundary.periodic_y, cfg.boundary.periodic_z]
    for d in range(cfg.dimension):
        if periodic[d]:
            length = float(box[1][d] - box[0][d])
            assert particles.h.max() < 0.5 * length, (d, particles.h.max(), length)
