"""flecsph.open / Snapshot (pandas, sarracen), the format slot and `flecsph export`."""

import argparse
import inspect
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import flecsph
from flecsph.core import hooks
from flecsph.core.config import ConfigError, load_config, run_config_model
from flecsph.core.errors import FlecsphError, UnknownComponentError
from flecsph.core.io.h5part import SnapshotWriter
from flecsph.core.particles import Particles
from flecsph.core.registry import OUTPUT_SLOTS, get_registry
from flecsph.plugins.generators.lattice import fill_box


def jittered_snapshot(prefix, dim=3, n_side=6, steps=(0.0,), lo=0.0, extra=True):
    """Particles with distinct values in every field (masses, velocities, an extra
    scalar and vector) written as H5part; returns (index path, particles)."""
    lat = fill_box([lo] * dim, [lo + 1.0] * dim, 1.0 / n_side, periodic=True, jitter=0.2, seed=3)
    rng = np.random.default_rng(7)
    p = Particles(lat.n, dim)
    p.x = lat.x
    p.v = rng.normal(size=(lat.n, dim))
    p.a = rng.normal(size=(lat.n, dim))
    p.m = rng.uniform(0.5, 1.5, lat.n) / lat.n
    p.rho = rng.uniform(0.9, 1.1, lat.n)
    p.u = rng.uniform(1, 2, lat.n)
    p.P = 0.4 * p.rho * p.u
    p.h = rng.uniform(0.2, 0.3, lat.n)
    p.c = np.sqrt(1.4 * p.P / p.rho)
    p.id = np.arange(lat.n, dtype=np.int64)[::-1].copy()
    if extra:
        p.require("alpha")[:] = rng.uniform(0, 1, lat.n)
        p.require("B", vector=True)[:] = rng.normal(size=(lat.n, dim))
    w = SnapshotWriter(prefix, dim, {"box_lo": lat.lo, "box_hi": lat.hi, "kernel": "wendland_c4",
                                     "config": "sph.eta = 1.5\ngravity.G = 2.0\n"})
    for k, t in enumerate(steps):
        w.write(p, step=5 * k, time=t, dt=1e-3)
    return w.index_path, p


def assert_same_fields(got: dict, p: Particles, names=None):
    for name in names or p.fields:
        np.testing.assert_array_equal(got[name], p.fields[name], err_msg=name)
        assert got[name].dtype == p.fields[name].dtype, name


# -- the format slot --------------------------------------------------------

def test_format_slot_is_listed_but_not_a_run_configuration_key():
    reg = get_registry()
    assert reg.kinds("format") == ["csv", "gadget4", "h5part", "vtk"]
    assert "format" in reg.all_slots() and "format" not in reg.slots()
    assert set(OUTPUT_SLOTS) == {"format"}
    assert "format" not in run_config_model().model_fields
    cfg = load_config(text="dimension = 1\n")  # no format key needed
    assert cfg.dimension == 1
    with pytest.raises(ConfigError, match=r"^<text>:2: format = 'vtk': unknown key 'format'"):
        load_config(text="dimension = 1\nformat = vtk\n")
    assert reg.slot_named("formats") == "format"
    with pytest.raises(UnknownComponentError, match=r"unknown format kind 'vkt' \(did you mean 'vtk'\?\); "
                                                    r"installed format kinds: csv, gadget4, h5part, vtk"):
        reg.entry("format", "vkt")


def test_every_format_is_documented():
    spec = hooks.Specs.flecsph_register_formats
    doc = inspect.getdoc(spec)
    assert ":param register:" in doc and ":return:" in doc and "Called" in doc
    for entry in get_registry().entries("format"):
        cls = entry.cls
        assert cls.summary and len(cls.summary) < 100 and cls.__doc__ and cls.suffix.startswith(".")
        for field, info in cls.Params.model_fields.items():
            assert info.description, (cls.name, field)


# -- flecsph.open ------------------------------------------------------------

def test_open_gives_fields_time_box_kernel(tmp_path):
    path, p = jittered_snapshot(tmp_path / "run", dim=2, steps=(0.0, 0.5))
    snap = flecsph.open(path)
    assert isinstance(snap, flecsph.Snapshot)
    assert (snap.step, snap.time, snap.iteration, snap.dimension, snap.n) == (1, 0.5, 5, 2, p.n)
    assert_same_fields(snap.fields, p)
    np.testing.assert_array_equal(snap.box[0], [0.0, 0.0])
    assert snap.kernel == "wendland_c4" and snap.h_convention.startswith("support radius")
    assert snap.G == 2.0 and snap.eta == 1.5 and snap.units is None
    assert flecsph.open(path, step=0).time == 0.0
    with pytest.raises(KeyError, match=r"has no field 'temp'; fields: B, P, a, alpha"):
        snap["temp"]
    with pytest.raises(FlecsphError, match=r"run.h5part: no step Step#7; the file has 2 step\(s\), Step#0..Step#1"):
        flecsph.open(path, step=7)


def test_to_pandas_columns_are_the_h5part_names(tmp_path):
    pytest.importorskip("pandas")
    path, p = jittered_snapshot(tmp_path / "run", dim=3)
    df = flecsph.open(path).to_pandas()
    assert list(df.columns) == ["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "m", "rho", "u", "P",
                                "h", "cs", "id", "alpha", "Bx", "By", "Bz"]
    np.testing.assert_array_equal(df["y"].to_numpy(), p.x[:, 1])
    np.testing.assert_array_equal(df["id"].to_numpy(), p.id)
    assert df.attrs["kernel"] == "wendland_c4" and df.attrs["dimension"] == 3


# -- sarracen: its interpolation of rho equals the run's rho ---------------------

def uniform_run(where, kernel, nx=24, dim=2):
    """A periodic uniform lattice evaluated by the hydro driver (final_time = 0):
    the run's own rho and h at step 0."""
    from flecsph.core.config import dump_config
    from flecsph.drivers.hydro import Run
    from flecsph.plugins.generators.lattice import smoothing_lengths

    where.mkdir()
    lat = fill_box([0.0] * dim, [1.0] * dim, 1.0 / nx, periodic=True)
    p = Particles(lat.n, dim)
    p.x, p.m, p.rho, p.u = lat.x, np.full(lat.n, 1.0 / lat.n), np.ones(lat.n), np.ones(lat.n)
    text = (f"dimension = {dim}\nkernel = {kernel}\ninitial_data = {where}/init.h5part\n"
            + "".join(f"boundary.periodic_{a} = yes\n" for a in "xyz"[:dim])
            + "time.final_time = 0\noutput.prefix = run\noutput.screen_every = 0\n")
    cfg = load_config(text=text)
    p.h = smoothing_lengths(cfg, p.m, p.rho)
    SnapshotWriter(where / "init", dim, {"box_lo": lat.lo, "box_hi": lat.hi}).write(p, 0, 0.0, 0.0)
    Run(cfg, dump_config(cfg), directory=where, echo=None).execute()
    return where / "run.h5part", lat


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c4"])
def test_sarracen_interpolation_of_rho_equals_the_runs_rho(tmp_path, kernel):
    pytest.importorskip("sarracen")
    path, lat = uniform_run(tmp_path / kernel, kernel)
    snap = flecsph.open(path)
    sdf = snap.to_sarracen()
    # sarracen's kernels reach R h: its h is flecsph's support radius / R
    radius = sdf.kernel.get_radius()
    assert radius == 2.0
    np.testing.assert_array_equal(sdf["h"].to_numpy() * radius, snap["h"])
    assert sdf.mcol == "m" and sdf.hcol == "h" and sdf.rhocol == "rho"
    if kernel == "cubic_spline":
        assert type(sdf.kernel).__name__ == "CubicSplineKernel"  # sarracen's own
    # pixel centres on the lattice sites: sarracen's SPH sum at the particles
    nx = lat.counts[0]
    img = sdf.sph_interpolate("rho", xlim=(lat.lo[0], lat.hi[0]), ylim=(lat.lo[1], lat.hi[1]),
                              x_pixels=nx, y_pixels=nx)
    ij = np.floor((snap["x"] - lat.lo) / lat.spacing).astype(int)
    at_particles = img[ij[:, 1], ij[:, 0]]
    # sarracen does not wrap periodic boxes: compare particles a support radius from the faces
    h = snap["h"].max()
    inner = np.all((snap["x"] > lat.lo + h) & (snap["x"] < lat.hi - h), axis=1)
    assert inner.sum() > 100
    rel = np.abs(at_particles[inner] / snap["rho"][inner] - 1)
    assert rel.max() < 1e-6, rel.max()  # measured 4e-8 (wendland_c4, 24^2): sarracen sums with fastmath
    # and both carry the kernel's density bias on a lattice: rho - 1 is small and the same
    bias = snap["rho"][inner] - 1.0
    assert 0 < np.abs(bias).max() < 0.01
    assert sdf.params["hfact"] == pytest.approx(snap.eta * snap.kernel_width / radius)


# -- exports -----------------------------------------------------------------

def test_gadget4_export_is_read_back_by_yts_gadget_frontend(tmp_path):
    yt = pytest.importorskip("yt")
    path, p = jittered_snapshot(tmp_path / "run", dim=3)
    from flecsph.drivers.export import export

    files = export(path, "gadget4")
    assert files == [tmp_path / "run.hdf5"]
    ds = yt.load(str(files[0]))
    assert type(ds).__name__ == "GadgetHDF5Dataset"
    ad = ds.all_data()
    ids = np.asarray(ad["PartType0", "ParticleIDs"]).astype(np.int64)
    assert len(ids) == p.n
    order = np.argsort(ids)
    ref = np.argsort(p.id)
    np.testing.assert_array_equal(np.asarray(ad["PartType0", "Masses"].to("code_mass"))[order], p.m[ref])
    np.testing.assert_array_equal(np.asarray(ad["PartType0", "Coordinates"].to("code_length"))[order],
                                  p.x[ref])
    np.testing.assert_array_equal(np.asarray(ad["PartType0", "SmoothingLength"].to("code_length"))[order],
                                  p.h[ref])
    # and flecsph reads it back bit for bit
    back = get_registry().get("format", "gadget4")().read(files[0])
    assert_same_fields(back.fields, p, ["x", "v", "a", "m", "rho", "u", "P", "h", "id"])


def test_gadget4_refuses_a_box_below_zero_unless_shifted(tmp_path):
    path, p = jittered_snapshot(tmp_path / "run", dim=2, lo=-0.5)
    from flecsph.drivers.export import export

    with pytest.raises(FlecsphError, match=r"^gadget4: .*run.h5part spans x in \[-0.5, 0.5\], y in \[-0.5, 0.5\]; "
                                           r"Gadget's box starts at 0: export with --option shift_to_origin=yes$"):
        export(path, "gadget4")
    assert not (tmp_path / "run.hdf5").exists()
    files = export(path, "gadget4", options=["shift_to_origin=yes"])
    back = get_registry().get("format", "gadget4")().read(files[0])
    np.testing.assert_allclose(back["x"], p.x, rtol=0, atol=1e-15)


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_vtk_export_parses_back(tmp_path, encoding):
    from flecsph.drivers.export import export
    from flecsph.plugins.formats.vtk import decode_array

    path, p = jittered_snapshot(tmp_path / "run", dim=2, steps=(0.0, 0.25))
    files = export(path, "vtk", options=[f"encoding={encoding}"])
    assert files == [tmp_path / "run.vtu"]
    root = ET.parse(files[0]).getroot()
    assert root.get("type") == "UnstructuredGrid" and root.get("header_type") == "UInt64"
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == piece.get("NumberOfCells") == str(p.n)
    pts = decode_array(piece.find("Points/DataArray")).reshape(-1, 3)
    np.testing.assert_array_equal(pts[:, :2], p.x)
    assert not pts[:, 2].any()
    types = decode_array(piece.find("Cells/DataArray[@Name='types']"))
    assert (types == 1).all()  # VTK_VERTEX
    arrays = {el.get("Name"): el for el in piece.find("PointData")}
    assert set(arrays) == {"v", "a", "m", "rho", "u", "P", "h", "cs", "id", "alpha", "B"}
    np.testing.assert_array_equal(decode_array(arrays["rho"]), p.rho)
    np.testing.assert_array_equal(decode_array(arrays["id"]), p.id)
    np.testing.assert_array_equal(decode_array(arrays["v"]).reshape(-1, 3)[:, :2], p.v)
    back = get_registry().get("format", "vtk")().read(files[0])
    assert back.time == 0.25 and back.dimension == 2
    assert_same_fields(back.fields, p)


def test_vtk_series_lists_every_step_with_its_time(tmp_path):
    from flecsph.drivers.export import export

    path, p = jittered_snapshot(tmp_path / "run", dim=3, steps=(0.0, 0.25, 0.5), extra=False)
    files = export(path, "vtk", all_steps=True)
    assert [f.name for f in files] == ["run.pvd", "run_00000.vtu", "run_00001.vtu", "run_00002.vtu"]
    rows = ET.parse(files[0]).getroot().findall("Collection/DataSet")
    assert [(r.get("timestep"), r.get("file")) for r in rows] == [
        ("0.0", "run_00000.vtu"), ("0.25", "run_00001.vtu"), ("0.5", "run_00002.vtu")]


def test_vtk_opens_in_vtks_own_reader(tmp_path):
    vtk = pytest.importorskip("vtk")
    from flecsph.drivers.export import export

    path, p = jittered_snapshot(tmp_path / "run", dim=3, extra=False)
    f = export(path, "vtk")[0]
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(f))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfPoints() == p.n and grid.GetNumberOfCells() == p.n
    from vtk.util.numpy_support import vtk_to_numpy

    np.testing.assert_array_equal(vtk_to_numpy(grid.GetPointData().GetArray("rho")), p.rho)


def test_csv_round_trip_is_bit_identical(tmp_path):
    from flecsph.drivers.export import export

    path, p = jittered_snapshot(tmp_path / "run", dim=3)
    f = export(path, "csv", step=0, output=tmp_path / "t0.csv")[0]
    back = get_registry().get("format", "csv")().read(f)
    assert_same_fields(back.fields, p)
    pd = pytest.importorskip("pandas")
    df = pd.read_csv(f, comment="#")
    np.testing.assert_array_equal(df["rho"].to_numpy(), p.rho)
    assert f.read_text().splitlines()[0] == '# time = 0.0'


def test_h5part_copy_reads_back(tmp_path):
    from flecsph.drivers.export import export

    path, p = jittered_snapshot(tmp_path / "run", dim=1, steps=(0.0, 1.0))
    files = export(path, "h5part", step=0)
    assert files[0] == tmp_path / "run_step00000.h5part"
    back = flecsph.open(files[0])
    assert back.time == 0.0 and back.kernel == "wendland_c4"
    assert_same_fields(back.fields, p)


# -- the export command --------------------------------------------------------

def parse(*argv):
    from flecsph.drivers import export

    parser = argparse.ArgumentParser(prog="flecsph")
    export.add_parser(parser.add_subparsers())
    return parser.parse_args(["export", *argv])


def test_export_command(tmp_path, capsys):
    path, _ = jittered_snapshot(tmp_path / "run", dim=3, extra=False)
    args = parse(str(path), "--to", "vtk", "--option", "encoding=ascii")
    assert args.func(args) == 0
    assert capsys.readouterr().out == f"flecsph: exported {path} to vtk: {tmp_path / 'run.vtu'}\n"
    with pytest.raises(FlecsphError, match=r"unknown format kind 'gadget' \(did you mean 'gadget4'\?\)"):
        args = parse(str(path), "--to", "gadget")
        args.func(args)
    with pytest.raises(FlecsphError, match=r"^--option encoding='zip': format vtk input should be 'binary' "
                                           r"or 'ascii' \(its options: encoding\)$"):
        args = parse(str(path), "--to", "vtk", "--option", "encoding=zip")
        args.func(args)
    with pytest.raises(FlecsphError, match=r"^--option colour: format vtk has no option 'colour' \(its options: encoding\)$"):
        args = parse(str(path), "--to", "vtk", "--option", "colour=red")
        args.func(args)
    with pytest.raises(FlecsphError, match=r"^-o .*nowhere/x.vtu: the folder '.*nowhere' does not exist$"):
        args = parse(str(path), "--to", "vtk", "-o", str(tmp_path / "nowhere" / "x.vtu"))
        args.func(args)
    with pytest.raises(FlecsphError, match=r"missing.h5part: no such file"):
        args = parse(str(tmp_path / "missing.h5part"), "--to", "csv")
        args.func(args)
