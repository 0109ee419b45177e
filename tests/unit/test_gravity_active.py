"""gravity(tree, active=...): the active particles' fields are the whole walk's,
bit for bit, at less cost (used by the distributed driver for a rank's own
particles)."""

import numpy as np
import pytest

from flecsph.core.gravity import gravity
from flecsph.core.tree import build_tree


@pytest.mark.parametrize("order,softening", [(0, "none"), (2, "none"), (3, "kernel")])
def test_active_particles_get_the_whole_walks_results(order, softening):
    rng = np.random.default_rng(order)
    n = 3000
    x = rng.normal(size=(n, 3)) * np.array([1.0, 0.7, 0.4])
    m = rng.uniform(0.5, 1.5, n) / n
    h = np.full(n, 0.05)
    tree = build_tree(x, m, h, bucket_size=16)
    opts = dict(theta=0.6, order=order, softening=softening,
                kernel="cubic_spline" if softening == "kernel" else None, parallel=False)
    full = gravity(tree, **opts)
    # a compact set of particles along the curve, as a rank owns
    active = np.zeros(n, dtype=bool)
    active[1000:1700] = True
    part = gravity(tree, active=active, **opts)
    np.testing.assert_array_equal(part.acc[active], full.acc[active])
    np.testing.assert_array_equal(part.pot[active], full.pot[active])
    assert not part.acc[~active].any()
    assert part.potential_energy == pytest.approx(0.5 * float(np.dot(tree.mass[active], full.pot[active])),
                                                  rel=1e-14)
    # the walk did less: pairs of two inactive cells were skipped
    assert part.n_cell_cell + part.n_p2p_cells < full.n_cell_cell + full.n_p2p_cells
