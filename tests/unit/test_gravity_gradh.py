"""Tables of the gravitational grad-h term: the softened potential of each kernel."""

import numpy as np
import pytest

from flecsph.core.config import load_config
from flecsph.core.gravity_gradh import tables


@pytest.mark.parametrize("kind", ["cubic_spline", "wendland_c2", "wendland_c4", "quintic_spline"])
def test_softened_potential_tables(kind):
    kernel = load_config(text=f"dimension = 3\nkernel = {kind}\n").component("kernel")
    tab = tables(kernel)
    q = np.linspace(0, 1, tab.n + 1)
    sigma = kernel.normalisation(3)
    args = kernel.args()
    # potential at the centre: -int rho / r dV = -4 pi sigma int_0^1 s f(s) ds (fine midpoint rule)
    s = (np.arange(200000) + 0.5) / 200000
    f = np.array([kernel.shape(float(v), args) for v in s[::50]])
    centre = -4 * np.pi * sigma * np.mean(s[::50] * f)
    assert tab.phi[0] == pytest.approx(centre, rel=2e-5)
    assert tab.mass[-1] == 1.0 and tab.phi[-1] == pytest.approx(-1.0, abs=1e-12)
    assert np.all(np.diff(tab.mass) >= 0) and np.all(np.diff(tab.phi) >= 0)
    # phi~' = M / q^2 (the force of the enclosed mass)
    mid = slice(200, tab.n - 1)
    dphi = (tab.phi[2:] - tab.phi[:-2]) / (2.0 / tab.n)
    assert np.allclose(dphi[mid.start - 1: mid.stop - 1], tab.mass[mid] / q[mid] ** 2, rtol=1e-5, atol=1e-6)
    # the tabulated kernel derivative is sigma f'
    for v in (0.1, 0.5, 0.9):
        i = int(v * tab.n)
        assert tab.dkernel[i] == pytest.approx(sigma * kernel.dshape(q[i], args), rel=1e-12, abs=1e-14)
