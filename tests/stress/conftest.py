"""Helpers of the stress tests: build a run from text (and, optionally, own particles), step it.

Every stress test is ``@pytest.mark.slow``; each asserts a bound and records
the measured value with :func:`record` (printed, run with ``-s`` to see it, and
kept as a junit property).  The loops run on one numba thread: on this shared
2-core machine the parallel regions of these small runs wait at their barriers
for descheduled threads and ran 5-14x slower on 2 threads
(``flecsph.drivers.bench.DEFAULT_THREADS``).
"""

import time

import numpy as np
import pytest

from flecsph.core import integrate
from flecsph.core.config import load_config
from flecsph.core.errors import FlecsphError
from flecsph.drivers.hydro import HydroSimulation, initial_particles


@pytest.fixture(autouse=True)
def one_thread():
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


@pytest.fixture
def record(record_property):
    """record(what, **values): print the measured values and keep them as junit properties."""

    def _record(what, **values):
        text = ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                         for k, v in values.items())
        print(f"\n[stress] {what}: {text}")
        for k, v in values.items():
            record_property(f"{what}: {k}", v)

    return _record


def config(text, *overrides):
    return load_config(text=text, overrides=["output.screen_every=0", "output.h5data_every=0",
                                             *overrides])


def simulation(cfg, particles=None, box=None):
    """A HydroSimulation of ``cfg`` on the given particles (default: the generator's)."""
    if particles is None:
        particles, box = initial_particles(cfg)
    return HydroSimulation(cfg, particles, box=box)


def evolve(sim, final_time, every=None, max_steps=10**7):
    """Initialise and step ``sim`` to ``final_time``; ``every(sim)`` after each step.

    Returns the wall time of the step loop.  Raises RunFailure (NaN, negative
    u, h diverging) from the driver's own checks, or FlecsphError when the
    step falls below its floor, as ``flecsph run`` does.
    """
    sim.initialise()
    if every is not None:
        every(sim)
    t0 = time.perf_counter()
    while sim.t < final_time * (1 - 1e-14) and sim.step < max_steps:
        dt = sim.next_dt([final_time])
        if not integrate.is_finite_step(dt) or dt < 1e-14 * final_time:
            raise FlecsphError(f"step {sim.step}, t = {sim.t:.6g}: time step {dt!r} below its floor")
        sim.advance(dt)
        if every is not None:
            every(sim)
    return time.perf_counter() - t0


def healthy(sim):
    """No NaN anywhere, no negative internal energy."""
    p = sim.p
    finite = all(np.isfinite(a).all() for a in (p.x, p.v, p.rho, p.u, p.P, p.h))
    return finite and bool((p.u >= 0).all())


@pytest.fixture
def sph():
    """The helpers above as one namespace (test modules cannot import conftest by name)."""
    from types import SimpleNamespace

    return SimpleNamespace(config=config, simulation=simulation, evolve=evolve, healthy=healthy)
