"""yt opens flecsph's H5part files (flecsph.yt_frontend, through yt's entry points)."""

import subprocess
import sys

import numpy as np
import pytest

yt = pytest.importorskip("yt")

from flecsph.core.io.h5part import SnapshotWriter  # noqa: E402
from flecsph.core.particles import Particles  # noqa: E402
from flecsph.plugins.generators.lattice import fill_box  # noqa: E402

ETA, WIDTH_C4_3D = 1.5, None


def lattice_snapshot(prefix, dim=3, nx=16, steps=(0.0,), kernel="wendland_c4", rho0=1.0, lo=0.0, hi=1.0):
    """A uniform periodic lattice of density rho0 in [lo, hi)^D written as H5part."""
    from flecsph.core.registry import get_registry

    lat = fill_box([lo] * dim, [hi] * dim, (hi - lo) / nx, periodic=True)
    p = Particles(lat.n, dim)
    p.x = lat.x
    p.m = np.full(lat.n, rho0 * lat.volume / lat.n)
    p.rho = np.full(lat.n, rho0)
    p.u = np.full(lat.n, 2.5)
    width = get_registry().get("kernel", kernel)().width(dim)
    p.h = ETA * width * (p.m / p.rho) ** (1.0 / dim)
    p.v = np.random.default_rng(1).normal(size=(lat.n, dim))
    text = "".join(f"boundary.periodic_{a} = yes\n" for a in "xyz"[:dim]) + f"sph.eta = {ETA}\n"
    w = SnapshotWriter(prefix, dim, {"box_lo": lat.lo, "box_hi": lat.hi, "kernel": kernel,
                                     "kernel_width": width, "config": text})
    for k, t in enumerate(steps):
        w.write(p, step=10 * k, time=t, dt=1e-3)
    return w.index_path, p, lat


def test_projection_of_a_uniform_box_is_its_column_density(tmp_path):
    path, p, lat = lattice_snapshot(tmp_path / "box", nx=16)
    ds = yt.load(str(path))
    assert type(ds).__name__ == "FlecsphDataset"
    prj = yt.ProjectionPlot(ds, "z", ("gas", "density"), buff_size=(64, 64))
    img = np.asarray(prj.frb["gas", "density"].to("code_mass/code_length**2"))
    sigma = p.m.sum() / float(np.prod(lat.hi[:2] - lat.lo[:2]))  # M / A = rho0 L
    assert sigma == pytest.approx(1.0)
    err = np.abs(img / sigma - 1.0)
    assert err.max() < 0.01, err.max()  # measured 5.0e-4 (wendland4, 16^3)


def test_fields_units_kernel_and_smoothing_length(tmp_path):
    path, p, lat = lattice_snapshot(tmp_path / "box", nx=8, kernel="cubic_spline")
    ds = yt.load(str(path))
    assert ds.kernel_name == "cubic"  # the same function of r/h: both have support h
    ad = ds.all_data()
    order = np.argsort(np.asarray(ad["io", "particle_index"]))
    pos = np.asarray(ad["io", "particle_position"].to("code_length"))[order]
    np.testing.assert_array_equal(pos, p.x)
    # yt's smoothing_length is the support radius, as flecsph's h: passed unchanged
    np.testing.assert_array_equal(np.asarray(ad["io", "smoothing_length"].to("code_length"))[order], p.h)
    np.testing.assert_array_equal(np.asarray(ad["io", "particle_mass"].to("code_mass"))[order], p.m)
    np.testing.assert_array_equal(np.asarray(ad["io", "particle_velocity"].to("code_velocity"))[order], p.v)
    np.testing.assert_array_equal(np.asarray(ad["io", "specific_thermal_energy"])[order], p.u)
    np.testing.assert_array_equal(np.asarray(ds.domain_left_edge), lat.lo)
    np.testing.assert_array_equal(np.asarray(ds.domain_right_edge), lat.hi)
    assert ds.periodicity == (True, True, True)
    assert ds.flecsph_units == "code" and float(ds.length_unit.to("cm")) == 1.0


def test_gaussian_kernel_falls_back_with_a_warning(tmp_path):
    path, _, _ = lattice_snapshot(tmp_path / "g", nx=4, kernel="gaussian")
    with pytest.warns(UserWarning, match="yt has no 'gaussian' kernel; its SPH smoothing uses 'wendland4'"):
        ds = yt.load(str(path))
    assert ds.kernel_name == "wendland4"


def test_time_series_and_step_files(tmp_path):
    path, _, _ = lattice_snapshot(tmp_path / "ts", nx=4, steps=(0.0, 0.25, 0.5))
    from flecsph.yt_frontend import load_series

    ts = load_series(path)
    assert [float(ds.current_time) for ds in ts] == [0.0, 0.25, 0.5]
    assert float(yt.load(str(path)).current_time) == 0.5  # the index: its last step
    assert float(yt.load(str(path), step=1).current_time) == 0.25
    assert float(yt.load(str(tmp_path / "ts_00001.h5part")).current_time) == 0.25
    globbed = yt.load(str(tmp_path / "ts_*.h5part"))
    assert sorted(float(ds.current_time) for ds in globbed) == [0.0, 0.25, 0.5]


def test_two_dimensional_run_loads_with_z_zero(tmp_path):
    path, p, _ = lattice_snapshot(tmp_path / "flat", dim=2, nx=8)
    ds = yt.load(str(path))
    ad = ds.all_data()
    order = np.argsort(np.asarray(ad["io", "particle_index"]))
    pos = np.asarray(ad["io", "particle_position"].to("code_length"))[order]
    np.testing.assert_array_equal(pos[:, :2], p.x)
    assert not pos[:, 2].any() and ds.flecsph_dimension == 2


def test_yt_load_finds_the_frontend_through_its_entry_point(tmp_path):
    path, _, _ = lattice_snapshot(tmp_path / "ep", nx=4)
    code = ("import sys, yt; ds = yt.load(sys.argv[1]); "
            "print(type(ds).__module__, type(ds).__name__, ds.kernel_name, 'flecsph.yt_frontend' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["flecsph.yt_frontend", "FlecsphDataset", "wendland4", "True"]


def test_other_hdf5_files_are_not_claimed(tmp_path):
    import h5py

    from flecsph.yt_frontend import FlecsphDataset

    with h5py.File(tmp_path / "other.h5part", "w") as f:
        f.create_group("Header")
    assert not FlecsphDataset._is_valid(str(tmp_path / "other.h5part"))
    (tmp_path / "text.h5part").write_text("not hdf5")
    assert not FlecsphDataset._is_valid(str(tmp_path / "text.h5part"))


def test_yt_projection_matches_flecsph_plots_column_density(tmp_path):
    """A non-uniform 3D field: yt's ProjectionPlot and `flecsph plot --project z`
    (both the wendland_c4 kernel, h the support radius) agree to 1%."""
    from flecsph.core.registry import get_registry
    from flecsph.drivers.plot import render

    import flecsph

    lat = fill_box([0.0] * 3, [1.0] * 3, 1.0 / 16, periodic=True, jitter=0.1, seed=5)
    p = Particles(lat.n, 3)
    p.x = lat.x
    r2 = ((lat.x - 0.5) ** 2).sum(axis=1)
    p.rho = 1.0 + 2.0 * np.exp(-r2 / 0.02)  # an overdense blob (a consistent m, rho, h set)
    p.m = p.rho * lat.volume / lat.n
    p.u = np.ones(lat.n)
    width = get_registry().get("kernel", "wendland_c4")().width(3)
    p.h = ETA * width * (p.m / p.rho) ** (1 / 3)
    text = "".join(f"boundary.periodic_{a} = yes\n" for a in "xyz")
    w = SnapshotWriter(tmp_path / "blob", 3, {"box_lo": lat.lo, "box_hi": lat.hi, "kernel": "wendland_c4",
                                              "config": text})
    w.write(p, 0, 0.0, 1e-3)
    ds = yt.load(str(w.index_path))
    n = 48
    prj = yt.ProjectionPlot(ds, "z", ("gas", "density"), buff_size=(n, n))
    theirs = np.asarray(prj.frb["gas", "density"].to("code_mass/code_length**2"))
    ours = render(flecsph.open(w.index_path), "rho", project="z", pixels=n).data
    assert theirs.shape == ours.shape
    rel = np.abs(theirs / ours - 1)
    assert rel.max() < 0.01, rel.max()  # measured 2.9e-5
    assert ours.max() / ours.min() > 1.3  # the blob is there
