"""I/O: H5part snapshots (round trips, FleCSPH files, crash safety), checkpoints
and the scalar log.

"Bitwise" below means the same dtype, shape and bytes (``tobytes``), so NaN
payloads and the sign of zero count too.
"""

import inspect
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from flecsph.core.io import (
    DataFileError,
    H_CONVENTION,
    ScalarLog,
    SnapshotWriter,
    conserved_columns,
    conserved_quantities,
    list_steps,
    read_checkpoint,
    read_restart,
    read_snapshot,
    relative_drifts,
    write_checkpoint,
)
from flecsph.core.particles import Particles

ATTRS = {"kernel": "wendland_c4", "config": "dimension = 2\nkernel = wendland_c4\n"}


def make_particles(n, dim, seed, extras=True):
    """Particles with every field random (the child of the crash test runs this source too)."""
    import numpy as np

    from flecsph.core.particles import Particles

    rng = np.random.default_rng(seed)
    p = Particles(n, dim)
    for name, arr in p.fields.items():
        if arr.dtype == np.float64:
            arr[...] = rng.standard_normal(arr.shape)
    p.id = rng.permutation(n).astype(np.int64) + 10**12  # ids survive, not regenerated
    if extras:
        p.require("alpha")[:] = rng.random(n)
        p.require("B", vector=True)[:] = rng.standard_normal((n, dim))
    return p


def assert_bitwise(expected: Particles, got: Particles):
    assert got.dim == expected.dim and got.n == expected.n
    assert sorted(got.fields) == sorted(expected.fields)
    for name, arr in expected.fields.items():
        other = got.fields[name]
        assert other.dtype == arr.dtype and other.shape == arr.shape, name
        assert other.tobytes() == arr.tobytes(), name


# ----------------------------------------------------------------------------
# snapshots: round trips and layout


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("paraview_compat", [True, False])
def test_snapshot_round_trip_is_bitwise(tmp_path, dim, paraview_compat):
    writer = SnapshotWriter(tmp_path / "run", dim, ATTRS, paraview_compat=paraview_compat)
    written = []
    for k in range(3):
        p = make_particles(17 + k, dim, seed=k)  # the particle count may change between steps
        p.u[0], p.rho[1] = np.nan, -0.0  # stored as they are (a failed run's snapshot is worth having)
        p.fields["type"] = np.arange(p.n, dtype=np.int32)  # a non-float extra field keeps its dtype
        writer.write(p, step=10 * k, time=0.1 * k, dt=0.01 * (k + 1))
        written.append(p)
    index = tmp_path / "run.h5part"
    assert list_steps(index) == [0, 1, 2]
    for k, p in enumerate(written):
        got, info = read_snapshot(index, k, check_finite=False)
        assert_bitwise(p, got)
        assert (info.step, info.snapshot, info.iteration) == (k, k, 10 * k)
        assert info.time == 0.1 * k and info.timestep == 0.01 * (k + 1)
        assert info.dimension == dim and info.missing == ()
        # each step file stands alone
        alone, alone_info = read_snapshot(tmp_path / f"run_{k:05d}.h5part", check_finite=False)
        assert_bitwise(p, alone)
        assert alone_info.snapshot == k and alone_info.attrs["kernel"] == "wendland_c4"
        # by default the NaN u is refused, naming the step file, the dataset and the particle
        with pytest.raises(DataFileError) as refused:
            read_snapshot(index, k)
        assert str(refused.value) == (f"{index} Step#{k} (run_{k:05d}.h5part): dataset 'u' is not finite "
                                      f"(NaN or inf) for particle id {p.id[0]}")
    last, info = read_snapshot(index, check_finite=False)  # default: the last step
    assert_bitwise(written[-1], last)
    assert info.step == 2 and info["time"] == info.time


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_snapshot_layout_names_and_attributes(tmp_path, dim):
    p = make_particles(8, dim, seed=1)
    SnapshotWriter(tmp_path / "run", dim, ATTRS).write(p, step=42, time=1.25, dt=1e-3, extra_attrs={"note": "x"})
    axes = "xyz"[:dim]
    with h5py.File(tmp_path / "run.h5part", "r") as f:
        assert list(f) == ["Step#0"]
        assert f.attrs["dimension"] == dim and f.attrs["dimension"].dtype == np.int32
        assert f.attrs["kernel"] == "wendland_c4"
        assert f.attrs["config"] == ATTRS["config"]
        assert f.attrs["h_convention"] == H_CONVENTION
        assert f.attrs["flecsph_version"]
        g = f["Step#0"]
        expected = {"x", "y", "z"}  # ParaView needs all three coordinates
        expected |= {"v" + a for a in axes} | {"a" + a for a in axes} | {"B" + a for a in axes}
        expected |= {"rho", "u", "P", "h", "m", "cs", "id", "alpha"}
        assert set(g) == expected
        for k, a in enumerate(axes):
            assert g[a][()].tobytes() == p.x[:, k].tobytes()
            assert g["v" + a][()].tobytes() == p.v[:, k].tobytes()
        for a in "xyz"[dim:]:
            assert not g[a][()].any()  # zero padding
        assert g["id"].dtype == np.int64 and g["cs"][()].tobytes() == p.c.tobytes()
        assert g.attrs["TimeValue"] == g.attrs["time"] == 1.25
        assert g.attrs["TimeValue"].shape == ()  # ParaView reads a scalar double
        assert g.attrs["iteration"] == 42 and g.attrs["iteration"].dtype == np.int64
        assert g.attrs["timestep"] == 1e-3 and g.attrs["note"] == "x"
        assert json.loads(g.attrs["flecsph_layout"])["x"] == list(axes)
    if dim < 3:
        got, _ = read_snapshot(tmp_path / "run.h5part")
        assert "y" not in got.fields and got.x.shape == (8, dim)


def test_paraview_compat_off_writes_only_the_run_dimensions(tmp_path):
    p = make_particles(5, 1, seed=2, extras=False)
    SnapshotWriter(tmp_path / "run", 1, ATTRS, paraview_compat=False).write(p, 0, 0.0, 0.1)
    SnapshotWriter(tmp_path / "run", 1, ATTRS, paraview_compat=False, start_step=None).write(p, 1, 0.1, 0.1)
    with h5py.File(tmp_path / "run.h5part", "r") as f:
        assert set(f["Step#1"]) == {"x", "vx", "ax", "rho", "u", "P", "h", "m", "cs", "id"}
    with h5py.File(tmp_path / "run_00001.h5part", "r") as f:
        assert list(f) == ["Step#1"]  # FleCSPH names the group of file _n Step#n


def test_separate_iterations(tmp_path):
    writer = SnapshotWriter(tmp_path / "out" / "run", 2, ATTRS, separate_iterations=True)
    parts = [make_particles(6, 2, seed=k) for k in range(3)]
    paths = [writer.write(p, step=k, time=0.5 * k, dt=0.5) for k, p in enumerate(parts)]
    assert not (tmp_path / "out" / "run.h5part").exists()
    assert [p.name for p in paths] == [f"run_{k:05d}.h5part" for k in range(3)]
    for k, path in enumerate(paths):
        assert list_steps(path) == [0]  # ParaView opens Step#0 of every file
        got, info = read_snapshot(path)
        assert_bitwise(parts[k], got)
        assert info.snapshot == k and info.time == 0.5 * k


def test_writer_clears_old_output_or_continues_it(tmp_path):
    prefix = tmp_path / "run"
    first = SnapshotWriter(prefix, 2, ATTRS)
    for k in range(3):
        first.write(make_particles(4, 2, seed=k), k, float(k), 1.0)
    again = SnapshotWriter(prefix, 2, ATTRS, start_step=None)  # restart appending
    assert again.next_step == 3 and again.removed_files == []
    again.write(make_particles(4, 2, seed=3), 3, 3.0, 1.0)
    assert list_steps(prefix.with_suffix(".h5part")) == [0, 1, 2, 3]
    assert read_snapshot(prefix.with_suffix(".h5part"), 1)[1].time == 1.0
    rewind = SnapshotWriter(prefix, 2, ATTRS, start_step=2)  # restart from snapshot 1: later ones go
    assert sorted(p.name for p in rewind.removed_files) == ["run_00002.h5part", "run_00003.h5part"]
    assert list_steps(prefix.with_suffix(".h5part")) == [0, 1]
    fresh = SnapshotWriter(prefix, 2, ATTRS)  # a new run clears the old one, as FleCSPH does
    assert len(fresh.removed_files) == 3 and not list(tmp_path.iterdir())


def test_writer_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="dimension"):
        SnapshotWriter(tmp_path / "run", 4, ATTRS)
    with pytest.raises(TypeError, match="'config'"):
        SnapshotWriter(tmp_path / "run", 2, {"config": None})
    writer = SnapshotWriter(tmp_path / "run", 2, ATTRS)
    with pytest.raises(ValueError, match="3D, the writer 2D"):
        writer.write(make_particles(3, 3, seed=0), 0, 0.0, 1.0)
    with pytest.raises(ValueError, match="reserved"):
        writer.write(make_particles(3, 2, seed=0), 0, 0.0, 1.0, extra_attrs={"TimeValue": 3.0})
    clash = make_particles(3, 2, seed=0)
    clash.require("vx")
    with pytest.raises(ValueError, match="'vx'"):
        writer.write(clash, 0, 0.0, 1.0)
    assert writer.steps == [] and not (tmp_path / "run.h5part").exists()


# ----------------------------------------------------------------------------
# files written by FleCSPH


def write_flecsph_file(path, dim, n=7):
    """A file as FleCSPH's outputDataHDF5 writes it: one file, hard Step#n groups,
    one-element array attributes, x/y/z and vx/vy/vz padded to 3D, no ax
    (output_acceleration off), and FleCSPH-only datasets."""
    rng = np.random.default_rng(5)
    data = []
    with h5py.File(path, "w") as f:
        f.attrs.create("dimension", [dim], dtype=np.int32)
        for step in range(2):
            g = f.create_group(f"Step#{step}")
            g.attrs.create("time", [0.25 * step], dtype=np.float64)
            g.attrs.create("iteration", [100 * step], dtype=np.int64)
            g.attrs.create("timestep", [1e-4], dtype=np.float64)
            d = {name: rng.standard_normal(n) for name in ("x", "y", "z", "vx", "vy", "vz",
                                                           "h", "rho", "u", "P", "m", "dt", "cs", "temp")}
            for a in "xyz"[dim:]:
                d[a] = np.zeros(n)
                d["v" + a] = np.zeros(n)
            d["id"] = np.arange(1, n + 1, dtype=np.int64)
            d["type"] = np.ones(n, dtype=np.int32)
            for name, arr in d.items():
                g.create_dataset(name, data=arr)
            data.append(d)
    return data


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_reads_flecsph_layout(tmp_path, dim):
    path = tmp_path / "flecsph.h5part"
    data = write_flecsph_file(path, dim)
    assert list_steps(path) == [0, 1]
    p, info = read_snapshot(path, step=1)
    d = data[1]
    axes = "xyz"[:dim]
    assert p.dim == dim and p.x.shape == (7, dim)
    assert np.array_equal(p.x, np.column_stack([d[a] for a in axes]))
    assert np.array_equal(p.v, np.column_stack([d["v" + a] for a in axes]))
    for field, ds in [("h", "h"), ("rho", "rho"), ("u", "u"), ("P", "P"), ("m", "m"), ("c", "cs")]:
        assert p.fields[field].tobytes() == d[ds].tobytes(), field
    assert np.array_equal(p.id, d["id"]) and p.id.dtype == np.int64
    assert not p.a.any()  # missing: zeros
    assert set(info.missing) == {"a" + a for a in axes}
    assert p.fields["type"].dtype == np.int32  # FleCSPH-only datasets become fields
    assert np.array_equal(p.fields["temp"], d["temp"]) and np.array_equal(p.fields["dt"], d["dt"])
    assert "y" not in p.fields and "vz" not in p.fields  # padding is not a field
    assert (info.time, info.iteration, info.timestep, info.dimension) == (0.25, 100, 1e-4, dim)
    assert read_snapshot(path, step=-2)[1].iteration == 0
    _, state = read_restart(path)
    attrs = state.pop("attrs")
    assert attrs["dimension"] in (1, 2, 3)
    assert state == {"time": 0.25, "step": 100, "dt": 1e-4, "snapshot": 1, "missing": ["a" + a for a in axes]}


def test_flecsph_file_without_dimension_attribute(tmp_path):
    path = tmp_path / "nodim.h5part"
    with h5py.File(path, "w") as f:
        g = f.create_group("Step#0")
        g["x"], g["y"] = np.arange(3.0), np.ones(3)
    p, info = read_snapshot(path)
    assert p.dim == 2 and "attribute time" in info.missing  # dim from the coordinates present
    assert read_snapshot(path, dim=1)[0].x.shape == (3, 1)


# ----------------------------------------------------------------------------
# crash safety


def test_sigkill_during_a_large_step_leaves_earlier_snapshots_intact(tmp_path):
    """Kill the writer (SIGKILL) while it writes a 51 MB step; the two earlier
    snapshots must read back bit for bit, and the index must list exactly them."""
    prefix, marker = tmp_path / "run", tmp_path / "big-step-started"
    big_n = 400_000  # 3D: 16 datasets x 8 bytes x 4e5 = 51 MB
    child = textwrap.dedent(inspect.getsource(make_particles)) + textwrap.dedent(f"""
        import os, sys, time, h5py
        from flecsph.core.io import SnapshotWriter
        prefix, marker = {str(prefix)!r}, {str(marker)!r}
        writer = SnapshotWriter(prefix, 3, {ATTRS!r})
        for k in range(2):
            writer.write(make_particles(1000 + k, 3, seed=k), step=10 * k, time=0.1 * k, dt=0.1)
        big = make_particles({big_n}, 3, seed=99, extras=False)
        create = h5py.Group.create_dataset
        def create_and_signal(self, *args, **kwargs):
            # the marker says the big step's file is open and partly written;
            # the pause keeps the write going long enough for the kill to land in it
            out = create(self, *args, **kwargs)
            if not os.path.exists(marker):
                open(marker, "w").close()
            time.sleep(0.05)
            return out
        h5py.Group.create_dataset = create_and_signal
        # the step is built in memory, then written in 16 MiB os.write calls:
        # slow them too, so the kill lands between two of them
        real_write = os.write
        def slow_write(fd, data):
            time.sleep(0.05)
            return real_write(fd, data)
        os.write = slow_write
        writer.write(big, step=20, time=0.2, dt=0.1)
        open(marker + ".finished", "w").close()
    """)
    proc = subprocess.Popen([sys.executable, "-c", child], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists():
            if proc.poll() is not None:
                pytest.fail(f"writer exited early: {proc.stderr.read().decode()}")
            if time.monotonic() > deadline:
                pytest.fail("the writer never started the large step")
            time.sleep(0.002)
        # let the big step's file grow to about half its final size, then kill
        while sum(f.stat().st_size for f in tmp_path.glob(".run_00002.h5part.tmp-*")) < 25_000_000:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("the large step finished or stalled before the kill")
            time.sleep(0.002)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()

    assert not (tmp_path / "big-step-started.finished").exists()
    assert not (tmp_path / "run_00002.h5part").exists()  # the big step never got its name
    partial = list(tmp_path.glob(".run_00002.h5part.tmp-*"))
    assert len(partial) == 1 and 25e6 < partial[0].stat().st_size < 51e6  # killed mid-write
    index = tmp_path / "run.h5part"
    assert list_steps(index) == [0, 1]
    for k in range(2):
        expected = make_particles(1000 + k, 3, seed=k)
        for source in (index, tmp_path / f"run_{k:05d}.h5part"):
            got, info = read_snapshot(source, -1 if source != index else k)
            assert_bitwise(expected, got)
            assert info.iteration == 10 * k and info.time == 0.1 * k
    # a restart continues the output and clears the debris
    writer = SnapshotWriter(prefix, 3, ATTRS, start_step=None)
    assert writer.next_step == 2 and not partial[0].exists()
    writer.write(make_particles(10, 3, seed=7), step=20, time=0.2, dt=0.1)
    assert list_steps(index) == [0, 1, 2]


# ----------------------------------------------------------------------------
# checkpoints


@pytest.mark.parametrize("dim", [1, 3])
def test_checkpoint_restart_is_bitwise(tmp_path, dim):
    p = make_particles(33, dim, seed=4)
    p.fields["type"] = np.arange(33, dtype=np.int32)
    p.x[0, 0] = np.nan  # a checkpoint stores whatever the run holds
    state = {
        "time": 0.1 + 0.2,  # not 0.3: the exact double must come back
        "step": 12345,
        "dt": np.float64(1.0) / 3.0,
        "rng_state": np.arange(624, dtype=np.uint32),
        "dt_history": np.array([1e-3, 2e-3, np.nan]),
        "scale": np.array(2.5),  # 0-d array
        "flag": True,
        "label": "kdk",
        "last_output": None,
        "outputs": [0.1, 0.2, 1 / 3],
        "big": 2**70,
    }
    path = tmp_path / "chk" / "restart.h5"
    write_checkpoint(path, p, state)
    got, got_state = read_checkpoint(path, check_finite=False)
    assert_bitwise(p, got)
    assert got_state.pop("missing") == []
    assert list(got_state) == list(state)
    for key, value in state.items():
        back = got_state[key]
        assert type(back) is type(value), key
        if isinstance(value, np.ndarray):
            assert back.dtype == value.dtype and back.shape == value.shape and back.tobytes() == value.tobytes()
        else:
            assert back == value, key
    with pytest.raises(DataFileError) as refused:  # a restart refuses the NaN position
        read_restart(path)
    assert str(refused.value) == (f"{path} particles: dataset 'x' is not finite (NaN or inf) "
                                  f"for particle id {p.id[0]}")
    p.x[0, 0] = 0.0
    write_checkpoint(path, p, {**state, "dt_history": np.array([1e-3, 2e-3])})
    assert read_restart(path)[1]["time"] == state["time"]
    assert [f.name for f in path.parent.iterdir()] == ["restart.h5"]  # no temporary left


def test_failed_checkpoint_keeps_the_previous_one(tmp_path):
    path = tmp_path / "restart.h5"
    p = make_particles(5, 2, seed=0)
    write_checkpoint(path, p, {"time": 1.0})
    before = path.read_bytes()
    with pytest.raises(TypeError, match="state\\['clock'\\]"):
        write_checkpoint(path, p, {"time": 2.0, "clock": object()})
    bad = make_particles(5, 2, seed=1)
    bad.fields["obj"] = np.array([object()] * 5, dtype=object)  # fails inside the HDF5 write
    with pytest.raises(TypeError):
        write_checkpoint(path, bad, {"time": 2.0})
    assert path.read_bytes() == before and [f.name for f in tmp_path.iterdir()] == ["restart.h5"]


def test_snapshot_is_a_restart_source(tmp_path):
    p = make_particles(9, 2, seed=3)
    SnapshotWriter(tmp_path / "run", 2, ATTRS).write(p, step=77, time=0.75, dt=2.5e-3)
    got, state = read_restart(tmp_path / "run.h5part")
    assert_bitwise(p, got)
    assert state.pop("attrs")["dimension"] == 2  # the file attributes come along
    assert state == {"time": 0.75, "step": 77, "dt": 2.5e-3, "snapshot": 0, "missing": []}


# ----------------------------------------------------------------------------
# errors


def test_read_errors_name_the_file_and_the_problem(tmp_path):
    missing = tmp_path / "nope.h5part"
    with pytest.raises(DataFileError, match="nope.h5part: no such file"):
        read_snapshot(missing)
    text = tmp_path / "notes.h5part"
    text.write_text("not hdf5\n")
    with pytest.raises(ValueError, match="notes.h5part: not an HDF5 file"):
        read_snapshot(text)
    with pytest.raises(ValueError, match="not an HDF5 file"):
        read_checkpoint(text)
    writer = SnapshotWriter(tmp_path / "run", 2, ATTRS)
    p = make_particles(6, 2, seed=0)
    writer.write(p, 0, 0.0, 1.0)
    index = tmp_path / "run.h5part"
    with pytest.raises(DataFileError, match=r"run.h5part: no step Step#5; the file has 1 step\(s\), Step#0..Step#0"):
        read_snapshot(index, 5)
    with pytest.raises(DataFileError, match="no step -2 counting from the end"):
        read_snapshot(index, -2)
    p.x[3, 1] = np.nan
    p.x[4, 0] = np.inf
    writer.write(p, 1, 1.0, 1.0)
    with pytest.raises(DataFileError) as refused:
        read_snapshot(index)
    assert str(refused.value) == (f"{index} Step#1 (run_00001.h5part): dataset 'x' is not finite "
                                  f"(NaN or inf) for particle id {p.id[4]}")
    assert np.isnan(read_snapshot(index, check_finite=False)[0].x[3, 1])
    with pytest.raises(DataFileError, match="not a flecsph checkpoint"):
        read_checkpoint(index)
    (tmp_path / "run_00000.h5part").unlink()
    with pytest.raises(DataFileError, match="Step#0 links to run_00000.h5part"):
        read_snapshot(index, 0)
    empty = tmp_path / "empty.h5"
    h5py.File(empty, "w").close()
    with pytest.raises(DataFileError, match="empty.h5: no Step#n groups"):
        read_snapshot(empty)
    with h5py.File(tmp_path / "short.h5part", "w") as f:
        g = f.create_group("Step#0")
        g["x"], g["rho"] = np.zeros(4), np.zeros(3)
    with pytest.raises(DataFileError, match="dataset 'rho' has shape \\(3,\\), expected \\(4,\\)"):
        read_snapshot(tmp_path / "short.h5part", dim=1)


# ----------------------------------------------------------------------------
# scalar log


def rotating_ring(dim, n=1000, radius=2.0, mass=0.3, omega=(0.0, 0.0, 0.7)):
    """A ring of radius R in the xy-plane rotating rigidly: v = omega x r."""
    theta = 2 * np.pi * np.arange(n) / n
    r3 = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.zeros(n)])
    v3 = np.cross(np.asarray(omega), r3)
    p = Particles(n, dim)
    p.x, p.v = r3[:, :dim], v3[:, :dim]
    p.m = np.full(n, mass)
    p.u = np.linspace(1.0, 2.0, n)
    return p


def test_conserved_quantities_of_a_rotating_ring():
    """Analytic: L = I omega with I = N m R^2 diag(1/2, 1/2, 1) for a ring in the
    xy-plane (sum cos^2 = N/2 for N >= 3 evenly spaced), E_kin = omega.L / 2,
    p = 0.  Tolerance 1e-13 relative: each term carries a few ulp from cos, sin
    and the products, and pairwise sums of N = 1000 add ~10 ulp."""
    n, radius, mass = 1000, 2.0, 0.3
    inertia = n * mass * radius**2
    ring2 = rotating_ring(2, n, radius, mass)
    q = conserved_quantities(ring2)
    assert list(q) == [name for name, _ in conserved_columns(2)]
    assert q["L_z"] == pytest.approx(inertia * 0.7, rel=1e-13)
    assert q["E_kin"] == pytest.approx(0.5 * inertia * 0.7**2, rel=1e-13)
    assert q["mass"] == pytest.approx(n * mass, rel=1e-13)
    assert q["E_int"] == pytest.approx(mass * n * 1.5, rel=1e-13)
    assert q["E_tot"] == q["E_kin"] + q["E_int"]
    assert abs(q["p_x"]) < 1e-13 * n * mass * 0.7 * radius and abs(q["p_y"]) < 1e-13 * n * mass * 0.7 * radius

    omega = np.array([0.3, -0.2, 0.7])
    q3 = conserved_quantities(rotating_ring(3, n, radius, mass, omega))
    expected_l = inertia * np.array([0.5, 0.5, 1.0]) * omega
    got_l = np.array([q3["L_x"], q3["L_y"], q3["L_z"]])
    assert np.allclose(got_l, expected_l, rtol=0, atol=1e-13 * np.abs(expected_l).max())
    assert q3["E_kin"] == pytest.approx(0.5 * omega @ expected_l, rel=1e-13)
    # away from the centre of mass v is not 0, yet sum m v still is
    assert np.abs([q3["p_x"], q3["p_y"], q3["p_z"]]).max() < 1e-13 * n * mass * 0.7 * radius

    q1 = conserved_quantities(rotating_ring(1, n, radius, mass))
    assert list(q1) == ["mass", "E_kin", "E_int", "E_tot", "p_x"]  # no angular momentum in 1D


def test_conserved_quantities_equal_direct_sums():
    """Against exactly rounded sums (math.fsum) of the same terms: the bound is
    a few ulp per term (products, numpy's cross) plus pairwise summation,
    64 ulp of the sum of |terms| for N = 257."""
    p = make_particles(257, 3, seed=8)
    p.m = np.abs(p.m)
    q = conserved_quantities(p)
    m, x, v = p.m, p.x, p.v
    terms = {
        "mass": m,
        "E_kin": 0.5 * m * (v**2).sum(axis=1),
        "E_int": m * p.u,
        "p_x": m * v[:, 0], "p_y": m * v[:, 1], "p_z": m * v[:, 2],
        "L_x": m * (x[:, 1] * v[:, 2] - x[:, 2] * v[:, 1]),
        "L_y": m * (x[:, 2] * v[:, 0] - x[:, 0] * v[:, 2]),
        "L_z": m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]),
    }
    for key, t in terms.items():
        bound = 64 * np.finfo(float).eps * math.fsum(np.abs(t))
        assert abs(q[key] - math.fsum(t)) <= bound, key
    assert q["E_tot"] == q["E_kin"] + q["E_int"]


def test_scalar_log_round_trips_and_flushes(tmp_path):
    path = tmp_path / "scalars.dat"
    columns = [("iteration", "1"), ("time", "T")] + conserved_columns(2)
    log = ScalarLog(path, columns)
    rows = []
    for k in range(3):
        ring = rotating_ring(2, 64, omega=(0, 0, 0.1 * (k + 1)))
        values = {"iteration": k, "time": k / 3, **conserved_quantities(ring)}
        log.log(values)
        rows.append([float(values[name]) for name, _ in columns])
        table = np.loadtxt(path, ndmin=2)  # flushed: readable while the log is open
        assert table.shape == (k + 1, len(columns))
    assert table.tobytes() == np.array(rows).tobytes()  # %.16e reads back bit for bit
    lines = path.read_text().splitlines()
    assert lines[0].split()[1:] == [name for name, _ in columns]
    assert lines[1].split()[1:4] == ["[1]", "[T]", "[M]"]
    assert np.genfromtxt(path, names=True).dtype.names == tuple(name for name, _ in columns)
    misspelt = {k: v for k, v in values.items() if k != "time"} | {"tim": 1.0}
    with pytest.raises(ValueError, match=r"missing \['time'\].*not columns of the log \['tim'\]"):
        log.log(misspelt)
    log.close()
    with ScalarLog(path, columns, append=True) as again:  # a restart continues the table
        again.log(values)
    assert np.loadtxt(path).shape == (4, len(columns))
    with pytest.raises(DataFileError, match="cannot append"):
        ScalarLog(path, ["iteration", "mass"], append=True)
    with pytest.raises(ValueError, match="without spaces"):
        ScalarLog(tmp_path / "bad.dat", [("time", "code time")])


def test_relative_drifts():
    q0 = {"mass": 2.0, "E_tot": -4.0, "p_x": 0.0}
    q = {"mass": 2.0, "E_tot": -3.0, "p_x": 1e-3}
    assert relative_drifts(q, q0) == {"dmass": 0.0, "dE_tot": 0.25}


# ----------------------------------------------------------------------------
# ParaView


PARAVIEW_PROBE = """
import json, sys
from paraview.simple import H5PartReader
from paraview import servermanager
from vtk.numpy_interface import dataset_adapter as dsa
reader = H5PartReader(FileName=sys.argv[1])
reader.UpdatePipelineInformation()
out = {"times": list(reader.TimestepValues), "steps": []}
for t in out["times"]:
    reader.UpdatePipeline(t)
    data = dsa.WrapDataObject(servermanager.Fetch(reader))
    out["steps"].append({"points": data.Points.tolist(), "rho": data.PointData["rho"].tolist()})
print("RESULT" + json.dumps(out))
"""


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView (pvpython) not installed")
def test_paraview_reads_the_index(tmp_path):
    """ParaView's own H5PartReader follows the index's external links, takes its
    time axis from TimeValue, and sees 1D points on the x axis (y, z padding)."""
    writer = SnapshotWriter(tmp_path / "run", 1, ATTRS)
    parts = [make_particles(5, 1, seed=k) for k in range(3)]
    for k, p in enumerate(parts):
        writer.write(p, step=k, time=0.5 * k, dt=0.5)
    probe = tmp_path / "probe.py"
    probe.write_text(PARAVIEW_PROBE)
    run = subprocess.run(["pvpython", "--force-offscreen-rendering", str(probe), str(tmp_path / "run.h5part")],
                         capture_output=True, text=True, timeout=120)
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("RESULT")]
    assert line, run.stdout + run.stderr
    result = json.loads(line[0][len("RESULT"):])
    assert result["times"] == [0.0, 0.5, 1.0]
    for p, step in zip(parts, result["steps"]):
        points = np.array(step["points"])
        assert np.array_equal(points[:, 0], p.x[:, 0]) and not points[:, 1:].any()
        assert np.array_equal(step["rho"], p.rho)


# ----------------------------------------------------------------------------
# restart bookkeeping and trust boundaries


def test_scalar_log_truncate_after_drops_the_rows_a_restart_recomputes(tmp_path):
    path = tmp_path / "run.scalars.dat"
    with ScalarLog(path, ["step", "time", "E"]) as log:
        for k in range(0, 110, 10):
            log.log({"step": k, "time": 0.1 * k, "E": 1.0 + k})
    with open(path, "a") as f:
        f.write("  1.1000000000000000e+02  1.1")  # the partial row of a killed run
    kept = path.read_text().splitlines()[:2 + 5]  # header, units, steps 0..40
    with ScalarLog(path, ["step", "time", "E"], append=True, truncate_after=40) as log:
        assert log.dropped_rows == 7  # 50..100 and the partial row
        log.log({"step": 50, "time": 5.0, "E": 51.5})
    lines = path.read_text().splitlines()
    assert lines[:7] == kept and len(lines) == 8
    table = np.loadtxt(path)
    assert table[:, 0].tolist() == [0, 10, 20, 30, 40, 50] and table[-1, 2] == 51.5
    # nothing past the restart point: the file is left as it was
    before = path.read_bytes()
    ScalarLog(path, ["step", "time", "E"], append=True, truncate_after=50).close()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.scalars.dat"]  # no temporary left
    with pytest.raises(DataFileError) as err:
        ScalarLog(path, ["step", "\x1b"][:1] + ["other"], append=True)
    assert "its columns are ['step', 'time', 'E'], not ['step', 'other']" in str(err.value)


def test_external_links_and_storage_are_refused_unless_allowed(tmp_path):
    p = make_particles(6, 1, seed=5, extras=False)
    SnapshotWriter(tmp_path / "run", 1, ATTRS).write(p, 0, 0.0, 1.0)
    secret = tmp_path / "secret.h5"
    with h5py.File(secret, "w") as f:
        f["payload"] = np.arange(6, dtype=float)
    raw = tmp_path / "secret.raw"
    raw.write_bytes(np.arange(6, dtype=float).tobytes())
    step = tmp_path / "run_00000.h5part"
    with h5py.File(step, "r+") as f:
        del f["Step#0/u"]
        f["Step#0/u"] = h5py.ExternalLink(str(secret), "/payload")
    index = tmp_path / "run.h5part"
    with pytest.raises(DataFileError) as err:
        read_snapshot(index)  # the index's own link to the step file is followed; the one inside is not
    assert str(err.value) == (f"{index} Step#0 (run_00000.h5part): dataset 'u' is an external link to "
                              f"'{secret}':'/payload', refused (set input.allow_external = yes to follow "
                              "links into other files)")
    with pytest.raises(DataFileError, match="dataset 'u' is an external link"):
        read_restart(step)
    got, _ = read_snapshot(index, allow_external=True)
    assert got.u.tolist() == list(range(6))
    with h5py.File(step, "r+") as f:
        del f["Step#0/u"]
        f["Step#0/u"] = p.u
        del f["Step#0/rho"]
        f["Step#0"].create_dataset("rho", shape=(6,), dtype="f8", external=[(str(raw), 0, 48)])
    assert read_restart(index, allow_external=True)[0].rho.tolist() == list(range(6))
    with pytest.raises(DataFileError) as err:
        read_restart(index)
    assert str(err.value) == (f"{index} Step#0 (run_00000.h5part): dataset 'rho' stores its data in another "
                              f"file ('{raw}'), refused (set input.allow_external = yes to read it)")
    # an index whose link leaves its folder is refused, though the target is a good step file
    (tmp_path / "sub").mkdir()
    with h5py.File(tmp_path / "sub" / "run.h5part", "w") as f:
        f["Step#0"] = h5py.ExternalLink("../run_00000.h5part", "/Step#0")
    with pytest.raises(DataFileError, match=r"Step#0 is an external link to '\.\./run_00000\.h5part':'/Step#0', "
                                            "not to a step file of this prefix beside the index"):
        read_snapshot(tmp_path / "sub" / "run.h5part")


def test_names_from_files_are_escaped_and_missing_u_is_reported(tmp_path):
    path = tmp_path / "evil.h5part"
    with h5py.File(path, "w") as f:
        f.attrs["dimension"] = np.int32(1)
        g = f.create_group("Step#0")
        g["x"], g["m"] = np.arange(3.0), np.ones(3)
        g.attrs["time"] = 0.5
        g["\x1b[2Jgone\x07"] = np.zeros(3)
    with pytest.raises(DataFileError) as err:
        read_snapshot(path)
    assert str(err.value) == f"{path} Step#0: dataset '\\x1b[2Jgone\\x07': not a valid field name"
    with h5py.File(path, "r+") as f:
        del f["Step#0"]["\x1b[2Jgone\x07"]
    p, info = read_snapshot(path)
    assert "u" in info.missing and not p.u.any()  # the reader does not invent u
    assert read_restart(path)[1]["missing"] == list(info.missing)
    with h5py.File(path, "r+") as f:
        f["Step#0"].attrs["time"] = np.nan
    with pytest.raises(DataFileError) as err:
        read_restart(path)
    assert str(err.value) == f"{path} Step#0: attribute 'time' = nan is not a finite number"


def test_a_layout_that_leaves_out_u_reports_u_missing(tmp_path):
    """A file whose flecsph_layout names no u (and has no u dataset) must not read
    as u = 0 silently: the driver refuses missing u unless the EOS is barotropic."""
    import json

    from flecsph.core.io.h5part import LAYOUT_ATTR

    path = tmp_path / "nou.h5part"
    with h5py.File(path, "w") as f:
        f.attrs["dimension"] = np.int32(1)
        g = f.create_group("Step#0")
        g["x"], g["m"], g["y"], g["z"] = np.arange(3.0), np.ones(3), np.zeros(3), np.zeros(3)
        g.attrs["time"] = 0.0
        g.attrs[LAYOUT_ATTR] = json.dumps({"x": ["x"], "m": "m"})
    p, info = read_snapshot(path)
    assert "u" in info.missing and not p.u.any()
