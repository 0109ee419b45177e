"""Faults around a run (issue 10): a second run on a live prefix, a full disk, an
output file that cannot be written, input without u.  Every refusal is one line
naming what is at fault; what was written before a fault is intact."""

import errno
import os
import re
import socket
import subprocess
import sys

import h5py
import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.core.io.h5part import list_steps, read_snapshot
from flecsph.drivers.hydro import Run

CLI = [sys.executable, "-c", "import sys; from flecsph.drivers.cli import main; sys.exit(main())"]

SOD = """\
dimension = 1
generator = sodtube
generator.lattice_nx = {nx}
boundary.periodic_x = yes
time.final_time = 1.0
output.prefix = {prefix}
output.h5data_every = 10
output.scalar_every = 5
output.screen_every = 0
"""


def _files(folder):
    return sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir())


def _snapshots(index):
    """Every snapshot of an index: [(iteration, {field: array})]."""
    out = []
    for k in range(len(list_steps(index))):
        particles, info = read_snapshot(index, k)
        out.append((info.iteration, {name: np.array(a) for name, a in particles.fields.items()}))
    return out


# -- the output lock ----------------------------------------------------------

def test_a_run_on_a_prefix_held_by_a_live_run_is_refused_and_touches_nothing(tmp_path, write):
    from flecsph.core.io.lock import OutputLock

    par = write(SOD.format(nx=240, prefix="sod") + "time.final_iteration = 5\n", "sod.par")
    res = subprocess.run([*CLI, "run", "sod.par"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    before = _files(tmp_path)
    with OutputLock(tmp_path / "sod.h5part"):
        held = _files(tmp_path)
        res = subprocess.run([*CLI, "run", par.name], cwd=tmp_path, capture_output=True, text=True,
                             timeout=300)
        assert _files(tmp_path) == held  # not one file written, removed or touched
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    assert re.fullmatch(rf"flecsph: error: output prefix 'sod' is in use by pid {os.getpid()} on host "
                        rf"{re.escape(socket.gethostname())} \(since [0-9-]+ [0-9:]+\): wait for it, or "
                        r"choose another output\.prefix", line), line
    assert _files(tmp_path) == before  # the lock file went with its holder


def test_two_runs_started_together_on_one_prefix_one_runs_the_other_is_refused(tmp_path, write):
    """They interleaved their steps in one index and both reported success."""
    write(SOD.format(nx=480, prefix="out/sod"), "sod.par")
    (tmp_path / "out").mkdir()
    procs = [subprocess.Popen([*CLI, "run", "sod.par"], cwd=tmp_path, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    results = [(p.pid, *p.communicate(timeout=600), p.returncode) for p in procs]
    codes = sorted(r[3] for r in results)
    assert codes == [0, 2], results
    (winner,) = [r for r in results if r[3] == 0]
    (loser,) = [r for r in results if r[3] == 2]
    line, = loser[2].splitlines()
    assert line.startswith(f"flecsph: error: output prefix 'out/sod' is in use by pid {winner[0]} on host "
                           f"{socket.gethostname()} (since "), line
    # the survivor's output is one run's, complete and consistent
    index = tmp_path / "out" / "sod.h5part"
    iterations = [it for it, _ in _snapshots(index)]
    from flecsph.core.io.checkpoint import read_checkpoint

    _, state = read_checkpoint(tmp_path / "out" / "sod.checkpoint.h5")
    final = state["step"]
    assert iterations == list(range(0, final, 10)) + [final] if final % 10 else list(range(0, final + 1, 10))
    assert state["time"] == 1.0
    rows = [int(float(r.split()[0])) for r in (tmp_path / "out" / "sod.scalars.dat").read_text().splitlines()[2:]]
    assert rows == sorted(set(rows)) and rows[0] == 0 and rows[-1] == final
    assert (tmp_path / "out" / "sod.config.par").read_text().startswith("# the resolved configuration")
    assert not (tmp_path / "out" / "sod.lock").exists()


# -- output errors --------------------------------------------------------------

@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB tmpfs (root only; skipped where it cannot be mounted)."""
    where = tmp_path / "small"
    where.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(where)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], capture_output=True)


def test_disk_full_ends_the_run_with_file_and_errno_and_a_checkpoint_elsewhere(tmp_path, write, small_disk):
    """ENOSPC segfaulted in h5py's close() (exit 139, no message).  Now: one line naming
    the file and errno; the earlier snapshots are bit for bit the uninterrupted run's;
    the checkpoint goes to output.checkpoint_dir (another disk) and restarts bitwise."""
    text = SOD.format(nx=480, prefix="small/sod") + "output.checkpoint_dir = ck\n"
    write(text, "full.par")
    res = subprocess.run([*CLI, "run", "full.par"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 3, res.stderr
    assert "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    m = re.fullmatch(r"flecsph: error: cannot write small/sod_(\d{5})\.h5part: \[Errno 28\] No space left on "
                     r"device.*; the run stopped at step (\d+), t = \S+; the (\d+) snapshots written before are "
                     r"intact in small/sod\.h5part; a checkpoint of step (\d+) is in ck/sod\.checkpoint\.h5 "
                     r"\(continue with --restart ck/sod\.checkpoint\.h5\)", line)
    assert m, line
    n_written, stopped = int(m.group(3)), int(m.group(2))
    assert int(m.group(1)) == n_written and int(m.group(4)) == stopped == 10 * n_written
    assert not [p for p in small_disk.iterdir() if p.name.startswith(".")]  # no temp file left

    # the uninterrupted run, on the big disk
    cfg = load_config(text=SOD.format(nx=480, prefix="sod"), overrides=[f"time.final_iteration={stopped + 20}"])
    (tmp_path / "ref").mkdir()
    sim = Run(cfg, dump_config(cfg), directory=tmp_path / "ref", echo=None).execute()
    ref = _snapshots(tmp_path / "ref" / "sod.h5part")
    kept = _snapshots(small_disk / "sod.h5part")
    assert [it for it, _ in kept] == [10 * k for k in range(n_written)]
    for (it, fields), (it_ref, fields_ref) in zip(kept, ref):
        assert it == it_ref and fields.keys() == fields_ref.keys()
        for name in fields:
            assert np.array_equal(fields[name], fields_ref[name]), (it, name)

    res = subprocess.run([*CLI, "run", "full.par", "--set", "output.prefix=again", "--set",
                          f"time.final_iteration={stopped + 20}", "--restart", "ck/sod.checkpoint.h5"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    from flecsph.core.io.checkpoint import read_checkpoint

    again, state = read_checkpoint(tmp_path / "ck" / "again.checkpoint.h5")  # checkpoint_dir again
    assert not (tmp_path / "again.checkpoint.h5").exists()
    assert state["step"] == sim.step and state["time"] == sim.t
    for name in ("x", "v", "u", "rho", "h", "P", "a", "id"):
        assert np.array_equal(again.fields[name], sim.p.fields[name]), name


def test_an_unwritable_snapshot_and_checkpoint_say_that_none_could_be_written(tmp_path, monkeypatch):
    """Fault injection (any machine): the third snapshot and the checkpoint after it
    fail with ENOSPC; the message says so and names the last good checkpoint."""
    from flecsph.core.io import checkpoint as ck
    from flecsph.core.io import h5part
    from flecsph.core.io._files import OutputError
    from flecsph.drivers.hydro import RunOutputError

    writes = {"snapshots": 0, "checkpoints": 0}
    real_write = h5part.SnapshotWriter.write
    real_checkpoint = ck.write_checkpoint

    def write(self, particles, step, *args, **kwargs):
        writes["snapshots"] += 1
        if writes["snapshots"] == 3 and self.index_path.name == "sod.h5part":
            raise OutputError(self._step_file(2), errno.ENOSPC)
        return real_write(self, particles, step, *args, **kwargs)

    def checkpoint(path, particles, state, **kwargs):
        writes["checkpoints"] += 1
        if state["step"] >= 20:
            raise OutputError(path, errno.ENOSPC)
        return real_checkpoint(path, particles, state, **kwargs)

    monkeypatch.setattr(h5part.SnapshotWriter, "write", write)
    monkeypatch.setattr(ck, "write_checkpoint", checkpoint)
    cfg = load_config(text=SOD.format(nx=240, prefix="sod"), overrides=["output.checkpoint_every=4"])
    run = Run(cfg, dump_config(cfg), directory=tmp_path, echo=None)
    with pytest.raises(RunOutputError) as info:
        run.execute()
    where = tmp_path / "sod"
    assert str(info.value) == (
        f"cannot write {where}_00002.h5part: [Errno 28] No space left on device; the run stopped at "
        f"step 20, t = {run.sim.t:.6g}; the 2 snapshots written before are intact in {where}.h5part; "
        f"no checkpoint could be written (cannot write {where}.checkpoint.h5: [Errno 28] No space left "
        f"on device); the last one, of step 16, is in {where}.checkpoint.h5 (output.checkpoint_dir = "
        "FOLDER puts checkpoints on another disk)")
    assert info.value.errno == errno.ENOSPC and info.value.checkpoint is None
    assert [it for it, _ in _snapshots(tmp_path / "sod.h5part")] == [0, 10]
    from flecsph.core.io.checkpoint import read_checkpoint

    assert read_checkpoint(tmp_path / "sod.checkpoint.h5")[1]["step"] == 16
    assert not (tmp_path / "sod.lock").exists()  # released on the way out


def test_a_failure_whose_diagnostic_cannot_be_written_still_reports_the_failure(tmp_path, monkeypatch):
    from flecsph.core.io import h5part
    from flecsph.core.io._files import OutputError
    from flecsph.drivers.hydro import RunFailure

    real_write = h5part.SnapshotWriter.write

    def write(self, *args, **kwargs):
        if "failed" in self.index_path.name:
            raise OutputError(self.index_path, errno.EROFS)
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(h5part.SnapshotWriter, "write", write)
    cfg = load_config(text=SOD.format(nx=240, prefix="sod"), overrides=["time.final_iteration=4"])
    run = Run(cfg, dump_config(cfg), directory=tmp_path, echo=None)
    run.sim.p.u[5] = -1.0
    with pytest.raises(RunFailure, match=r"^initial data: particle id \d+ went bad") as info:
        run.execute()
    assert info.value.failed_path is None
    assert info.value.failed_error == f"cannot write {tmp_path}/sod.failed.h5part: [Errno 30] Read-only file system"


# -- input without u --------------------------------------------------------------

def _without_u(tmp_path, write):
    res = subprocess.run([*CLI, "generate", str(write(SOD.format(nx=240, prefix="x"), "gen.par")), "--set",
                          "output.initial_data_prefix=start"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "start_00000.h5part", "r+") as f:  # a FleCSPH-style file without u
        del f["Step#0/u"]
        del f["Step#0"].attrs["flecsph_layout"]
    return tmp_path / "start_00000.h5part"


def test_initial_data_without_u_is_refused_unless_the_eos_is_barotropic(tmp_path, write):
    """A file without u silently got u = 0."""
    data = _without_u(tmp_path, write)
    text = (f"dimension = 1\ninitial_data = {data.name}\nboundary.periodic_x = yes\n"
            "time.final_iteration = 3\noutput.prefix = nou\noutput.screen_every = 0\n")
    res = subprocess.run([*CLI, "run", str(write(text, "nou.par"))], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    assert line == ("flecsph: error: initial_data = start_00000.h5part: the file has no internal energy "
                    "(dataset 'u'), and eos = ideal needs it: write u into the file (or generate the "
                    "initial data with `flecsph generate`), or select a barotropic EOS (eos = polytrope, "
                    "white_dwarf)"), line
    assert not list(tmp_path.glob("nou.*h5*"))
    res = subprocess.run([*CLI, "run", str(write(text + "eos = polytrope\neos.K = 1.0\n", "baro.par"))],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    particles, _ = read_snapshot(tmp_path / "nou.h5part", 0)
    assert np.all(particles.u > 0)  # u = u(rho) of the polytrope


def test_a_restart_without_u_is_refused_naming_the_file(tmp_path, write):
    data = _without_u(tmp_path, write)
    text = "dimension = 1\ngenerator = sodtube\nboundary.periodic_x = yes\noutput.prefix = r\n"
    res = subprocess.run([*CLI, "run", str(write(text, "r.par")), "--restart", data.name], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    assert line.startswith("flecsph: error: --restart start_00000.h5part: the file has no internal energy "
                           "(dataset 'u'), and eos = ideal needs it"), line


def test_a_checkpoint_with_nan_time_is_refused_promptly(tmp_path, write):
    """It ran forever writing NaN-time snapshots."""
    text = SOD.format(nx=240, prefix="nan") + "time.final_iteration = 3\n"
    par = write(text, "nan.par")
    res = subprocess.run([*CLI, "run", par.name], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "nan.checkpoint.h5", "r+") as f:
        f["state"].attrs["time"] = np.nan
    res = subprocess.run([*CLI, "run", par.name, "--set", "time.final_iteration=6", "--restart",
                          "nan.checkpoint.h5"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    line, = res.stderr.splitlines()
    assert line.startswith("flecsph: error: nan.checkpoint.h5") and "time" in line, line


def test_external_storage_in_initial_data_needs_input_allow_external(tmp_path, write):
    """A dataset whose bytes live in another file (it copied that file into the outputs)."""
    text = SOD.format(nx=240, prefix="x")
    res = subprocess.run([*CLI, "generate", str(write(text, "gen.par")), "--set",
                          "output.initial_data_prefix=start"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "start_00000.h5part", "r+") as f:
        u = f["Step#0/u"][...]
        del f["Step#0/u"]
        u.astype("<f8").tofile(tmp_path / "raw.bin")
        f["Step#0"].create_dataset("u", shape=u.shape, dtype="<f8", external=[("raw.bin", 0, u.nbytes)])
    run = (f"dimension = 1\ninitial_data = start_00000.h5part\nboundary.periodic_x = yes\n"
           "time.final_iteration = 2\noutput.prefix = ext\noutput.screen_every = 0\n")
    par = write(run, "ext.par")
    res = subprocess.run([*CLI, "run", par.name], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line, = res.stderr.splitlines()
    assert line == ("flecsph: error: start_00000.h5part Step#0: dataset 'u' stores its data in another file "
                    "('raw.bin'), refused (set input.allow_external = yes to read it)"), line
    assert [p.name for p in tmp_path.glob("ext*")] == ["ext.par"]  # no output of the run
    res = subprocess.run([*CLI, "run", par.name, "--set", "input.allow_external=yes"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    particles, _ = read_snapshot(tmp_path / "ext.h5part", 0)
    assert np.array_equal(np.sort(particles.u), np.sort(u))


def test_output_by_time_and_flecsphs_reductions_file(tmp_path):
    """output.scalar_dt / screen_dt put rows and progress lines on multiples of their
    interval (the steps end on them), output.scalar_format = flecsph_reductions also
    writes FleCSPH's scalar_reductions.dat, and sph.update_uniform_h keeps one h that
    follows the mean density."""
    import subprocess
    import sys

    import numpy as np

    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    cli = [sys.executable, "-c", "import sys; from flecsph.drivers.cli import main; sys.exit(main())"]
    proc = subprocess.run(cli + ["run", str(root / "examples/sodtube_1d.par"),
                                 "--set", "output.scalar_dt=0.05", "--set", "output.screen_dt=0.1",
                                 "--set", "output.scalar_format=flecsph_reductions",
                                 "--set", "output.prefix=bytime"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = np.genfromtxt(tmp_path / "bytime.scalars.dat", names=True)
    np.testing.assert_allclose(rows["time"], [0.0, 0.05, 0.1, 0.15, 0.2], rtol=1e-12, atol=1e-15)
    progress = [line for line in proc.stdout.splitlines() if line.startswith("step")]
    assert len(progress) == 2 and "t = 1.000000e-01" in progress[0]
    reductions = np.loadtxt(tmp_path / "scalar_reductions.dat")
    assert reductions.shape[0] == 5  # the same rows, in FleCSPH's layout
    proc = subprocess.run(cli + ["run", str(root / "examples/sodtube_1d.par"),
                                 "--set", "sph.variable_h=no", "--set", "sph.update_uniform_h=yes",
                                 "--set", "formulation.grad_h=no",
                                 "--set", "time.final_iteration=10", "--set", "output.prefix=uni"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    from flecsph.core.io.h5part import read_snapshot

    from flecsph.core.config import load_config

    p, info = read_snapshot(tmp_path / "uni.h5part")
    assert np.ptp(p.h) == 0.0  # one h for all
    cfg = load_config(root / "examples/sodtube_1d.par")
    eta_c = cfg.sph.eta * float(info.attrs["kernel_width"])
    # the one h follows the density: the mean of eq. 8's over the last density (1D)
    assert float(p.h[0]) == pytest.approx(eta_c * float(np.mean(p.m / p.rho)), rel=1e-12)
    first, _ = read_snapshot(tmp_path / "uni.h5part", 0)
    assert float(p.h[0]) != float(first.h[0])
