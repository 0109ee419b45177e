"""flecsph plot: SPH renderings (uniform fields render uniform, the Sedov shell at
the analytic radius) and the scalar log."""

import argparse

import numpy as np
import pytest

pytest.importorskip("scipy")
pytest.importorskip("matplotlib")

import flecsph  # noqa: E402
from flecsph.core.errors import FlecsphError  # noqa: E402
from flecsph.core.io.h5part import SnapshotWriter  # noqa: E402
from flecsph.core.particles import Particles  # noqa: E402
from flecsph.drivers import plot  # noqa: E402
from flecsph.plugins.generators.lattice import fill_box  # noqa: E402


def uniform(prefix, dim, nx, rho0=2.0, kernel="wendland_c4", lo=0.0, L=1.0):
    """A periodic lattice of density rho0 with h = 1.5 width (m/rho)^(1/D), as H5part."""
    from flecsph.core.registry import get_registry

    lat = fill_box([lo] * dim, [lo + L] * dim, L / nx, periodic=True)
    p = Particles(lat.n, dim)
    p.x = lat.x
    p.m = np.full(lat.n, rho0 * lat.volume / lat.n)
    p.rho = np.full(lat.n, rho0)
    p.u = np.full(lat.n, 3.0)
    p.h = 1.5 * get_registry().get("kernel", kernel)().width(dim) * (p.m / p.rho) ** (1 / dim)
    text = "".join(f"boundary.periodic_{a} = yes\n" for a in "xyz"[:dim])
    w = SnapshotWriter(prefix, dim, {"box_lo": lat.lo, "box_hi": lat.hi, "kernel": kernel, "config": text})
    w.write(p, 0, 0.0, 1e-3)
    return flecsph.open(w.index_path), lat


def test_uniform_field_renders_uniform_2d(tmp_path):
    snap, _ = uniform(tmp_path / "u2", 2, 32)
    for field, value in (("rho", 2.0), ("u", 3.0)):
        img = plot.render(snap, field, pixels=80)
        assert img.data.shape == (80, 80) and img.kind == "map"
        # periodic wrap: the edges are as uniform as the middle
        assert np.abs(img.data / value - 1).max() < 0.01, (field, np.abs(img.data / value - 1).max())
    img = plot.render(snap, "u", pixels=40, normalise=True)
    np.testing.assert_allclose(img.data, 3.0, rtol=1e-12)  # Shepard: exact for a constant


def test_uniform_box_slice_and_column_density_3d(tmp_path):
    snap, lat = uniform(tmp_path / "u3", 3, 12, rho0=2.0)
    sl = plot.render(snap, "rho", slice_at=("z", 0.37), pixels=48)
    assert sl.kind == "slice" and sl.where == "z = 0.37" and sl.axes == ("x", "y")
    assert np.abs(sl.data / 2.0 - 1).max() < 0.01
    prj = plot.render(snap, "rho", project="z", pixels=48)
    column = 2.0 * (lat.hi[2] - lat.lo[2])  # rho0 L
    assert np.abs(prj.data / column - 1).max() < 0.01, np.abs(prj.data / column - 1).max()
    prx = plot.render(snap, "rho", project="x", pixels=24)
    assert prx.axes == ("y", "z") and np.abs(prx.data / column - 1).max() < 0.01


def test_column_kernel_integrates_to_one_over_the_plane():
    from flecsph.core.registry import get_registry

    for kind in ("cubic_spline", "wendland_c4", "quintic_spline"):
        s, F = plot.column_kernel(get_registry().get("kernel", kind)())
        assert np.trapezoid(2 * np.pi * s * F, s) == pytest.approx(1.0, abs=2e-4), kind


def sedov_run(tmp_path):
    from flecsph.core.config import dump_config, load_config
    from flecsph.drivers.hydro import Run

    text = ("dimension = 2\ngenerator = sedov\ngenerator.lattice_nx = 40\neos = ideal\neos.gamma = 1.4\n"
            "boundary.periodic_x = yes\nboundary.periodic_y = yes\ntime.final_time = 0.05\n"
            "output.prefix = sedov\noutput.h5data_every = 1000\noutput.screen_every = 0\n")
    cfg = load_config(text=text)
    Run(cfg, dump_config(cfg), directory=tmp_path, echo=None).execute()
    return tmp_path / "sedov.h5part"


def test_sedov_shell_sits_at_the_analytic_radius(tmp_path):
    from flecsph.analytic.sedov import shock_radius

    path = sedov_run(tmp_path)
    snap = flecsph.open(path)
    assert snap.time == pytest.approx(0.05)
    img = plot.render(snap, "rho", pixels=200)
    X, Y = np.meshgrid(img.x, img.y)
    r = np.hypot(X, Y).ravel()
    edges = np.linspace(0, 0.5, 101)
    k = np.digitize(r, edges)
    profile = np.array([img.data.ravel()[k == i].mean() for i in range(1, len(edges))])
    peak = 0.5 * (edges[1:] + edges[:-1])[profile.argmax()]
    R = shock_radius(snap.time, 1.0, 1.0, 1.4, 2)
    h = np.median(snap["h"])
    # the smoothed shell peaks just behind the shock: measured 0.2125 vs 0.2245 (0.15 h)
    assert R - 0.3 * h < peak <= R, (peak, R, h)
    assert profile.max() > 1.5 and profile[:20].max() < 0.5  # a dense shell around an empty core
    # the scalar log: energies and momenta against time
    table = plot._read_scalars(tmp_path / "sedov.scalars.dat")
    raw = np.loadtxt(tmp_path / "sedov.scalars.dat")
    np.testing.assert_array_equal(table["time"], raw[:, 1])
    png = plot.plot_scalars(tmp_path / "sedov.scalars.dat", tmp_path / "scalars.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_has_labels_and_a_colour_bar(tmp_path):
    snap, _ = uniform(tmp_path / "f", 3, 6)
    img = plot.render(snap, "rho", project="z", pixels=16)
    fig = plot.image_figure(img)
    ax, bar = fig.axes
    assert ax.get_xlabel() == "x (code units)" and ax.get_ylabel() == "y (code units)"
    assert bar.get_ylabel() == r"column density $\int\rho\,dz$ (code units)"
    assert ax.get_title() == "rho, projection along z, t = 0"
    out = plot.plot_image(img, tmp_path / "f.png", log=True)
    import matplotlib.image

    assert matplotlib.image.imread(out).ndim == 3


def parse(*argv):
    parser = argparse.ArgumentParser(prog="flecsph")
    plot.add_parser(parser.add_subparsers())
    return parser.parse_args(["plot", *argv])


def test_plot_command_and_its_errors(tmp_path, capsys):
    snap, _ = uniform(tmp_path / "c", 3, 6)
    args = parse(str(snap.path), "--project", "z", "--pixels", "32")
    assert args.func(args) == 0
    out = tmp_path / "c.rho.projz.00000.png"
    assert capsys.readouterr().out == f"flecsph: plot: {out}\n" and out.is_file()
    for argv, message in (
        (("--field", "temp"), r"c.h5part: no field 'temp' to render; fields: x, y, z, vx"),
        (("--slice", "w=1"), r"^--slice 'w=1': expected AXIS=VALUE with AXIS x, y or z$"),
        (("--slice", "z=top"), r"^--slice 'z=top': 'top' is not a number$"),
        (("--pixels", "0"), r"^--pixels 0: must be at least 1$"),
        (("-o", str(tmp_path / "no" / "x.png")), r"the folder '.*no' does not exist$"),
    ):
        args = parse(str(snap.path), *argv)
        with pytest.raises(FlecsphError, match=message):
            args.func(args)
    flat, _ = uniform(tmp_path / "d", 2, 6)
    args = parse(str(flat.path), "--project", "z")
    with pytest.raises(FlecsphError, match="^--slice and --project are for 3D runs: a 2D run renders its own plane$"):
        args.func(args)
