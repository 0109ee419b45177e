"""`mpiexec -n N flecsph run FILE` against `flecsph run FILE`: the same snapshots,
scalar log and checkpoint; a checkpoint of 4 ranks restarts on 2 and on 1; one
rank's failure ends every rank with its message and leaves the snapshots whole."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CLI = [sys.executable, "-c", "import sys; from flecsph.drivers.cli import main; sys.exit(main())"]

pytestmark = pytest.mark.mpi


def _mpiexec():
    exe = shutil.which("mpiexec")
    if exe is None:
        pytest.skip("no mpiexec (pip install mpich)")
    return exe


def _run(cwd, ranks, *args, timeout=600):
    cmd = ([_mpiexec(), "-n", str(ranks)] if ranks > 1 else []) + CLI + ["run", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _fields(path, step=-1):
    from flecsph.core.io.h5part import read_snapshot

    p, info = read_snapshot(path, step)
    order = np.argsort(p.id)  # a serial run's snapshots are in tree order, several ranks' by id
    return {k: np.array(v)[order] for k, v in p.fields.items()}, info.time


def _close(a, b, what, rel=1e-12):
    for name in ("x", "v", "u", "rho", "h", "P", "m", "id"):
        scale = float(np.abs(a[name]).max()) or 1.0
        diff = float(np.abs(a[name] - b[name]).max()) / scale
        assert diff <= rel, f"{what}: {name} differs by {diff:.3e} (relative)"


KH = ["--set", "generator.lattice_nx=32", "--set", "output.h5data_every=5"]


def test_two_ranks_write_what_one_rank_writes(tmp_path):
    scene = str(ROOT / "examples/kelvin_helmholtz_2d.par")
    sets = KH + ["--set", "time.final_iteration=15"]
    one = _run(tmp_path, 1, scene, *sets, "--set", "output.prefix=one")
    assert one.returncode == 0, one.stderr[-2000:]
    two = _run(tmp_path, 2, scene, *sets, "--set", "output.prefix=two")
    assert two.returncode == 0, two.stderr[-2000:]
    assert "error" not in two.stderr
    # one summary, from rank 0
    assert two.stdout.count("flecsph: done:") == 1 and "1024 particles" in two.stdout
    from flecsph.core.io.h5part import list_steps

    assert list_steps(tmp_path / "two.h5part") == list_steps(tmp_path / "one.h5part")
    for step in list_steps(tmp_path / "one.h5part"):
        a, ta = _fields(tmp_path / "one.h5part", step)
        b, tb = _fields(tmp_path / "two.h5part", step)
        assert ta == tb
        _close(a, b, f"snapshot {step}")
    la = np.loadtxt(tmp_path / "one.scalars.dat")
    lb = np.loadtxt(tmp_path / "two.scalars.dat")
    assert la.shape == lb.shape
    np.testing.assert_allclose(lb, la, rtol=1e-12, atol=1e-14)  # sums over ranks in another order


def test_a_checkpoint_of_four_ranks_continues_on_two_and_on_one(tmp_path):
    scene = str(ROOT / "examples/kelvin_helmholtz_2d.par")
    full = _run(tmp_path, 1, scene, *KH, "--set", "time.final_iteration=20", "--set", "output.prefix=full")
    assert full.returncode == 0, full.stderr[-2000:]
    four = _run(tmp_path, 4, scene, *KH, "--set", "time.final_iteration=10", "--set", "output.prefix=four")
    assert four.returncode == 0, four.stderr[-2000:]
    checkpoint = tmp_path / "four.checkpoint.h5"
    ref, t_ref = _fields(tmp_path / "full.h5part")
    for ranks in (2, 1):
        work = tmp_path / f"on{ranks}"
        work.mkdir()
        shutil.copy(checkpoint, work / "four.checkpoint.h5")
        again = _run(work, ranks, scene, *KH, "--set", "time.final_iteration=20",
                     "--set", f"output.prefix=cont{ranks}", "--restart", "four.checkpoint.h5")
        assert again.returncode == 0, again.stderr[-2000:]
        got, t = _fields(work / f"cont{ranks}.h5part")
        assert t == pytest.approx(t_ref, rel=1e-14)
        _close(ref, got, f"4 ranks to step 10, then {ranks} to 20, against 1 rank throughout")


def test_one_rank_failing_ends_every_rank_with_its_message(tmp_path):
    scene = str(ROOT / "examples/kelvin_helmholtz_2d.par")
    cmd = [_mpiexec(), "-n", "2", sys.executable, str(HERE / "_fail_on_rank.py"), "1", "12", scene,
           *KH, "--set", "time.final_iteration=40", "--set", "output.prefix=bad"]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    seconds = time.monotonic() - t0
    assert proc.returncode != 0
    assert "rank 1 of 2: step 12: injected fault on rank 1" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert seconds < 60  # (start-up included; the abort itself is immediate)
    from flecsph.core.io.h5part import list_steps, read_snapshot

    steps = list_steps(tmp_path / "bad.h5part")
    assert steps == [0, 1, 2]  # snapshots of steps 0, 5, 10: complete, readable
    for n in steps:
        p, _ = read_snapshot(tmp_path / "bad.h5part", n)
        assert p.n == 1024


def test_a_star_with_self_gravity_runs_on_two_ranks_and_relaxation_is_refused_plainly(tmp_path):
    scene = str(ROOT / "examples/polytrope_star.par")
    sets = ["--set", "generator.n_particles=3000", "--set", "time.final_iteration=6",
            "--set", "output.h5data_every=3", "--set", "output.h5data_dt=none"]
    one = _run(tmp_path, 1, scene, *sets, "--set", "output.prefix=one", timeout=300)
    assert one.returncode == 0, one.stderr[-2000:]
    two = _run(tmp_path, 2, scene, *sets, "--set", "output.prefix=two", timeout=300)
    assert two.returncode == 0, two.stderr[-2000:]
    a, _ = _fields(tmp_path / "one.h5part")
    b, _ = _fields(tmp_path / "two.h5part")
    _close(a, b, "star on 2 ranks")
    la = np.genfromtxt(tmp_path / "one.scalars.dat", names=True)
    lb = np.genfromtxt(tmp_path / "two.scalars.dat", names=True)
    np.testing.assert_allclose(lb["E_grav"], la["E_grav"], rtol=1e-13)  # E_grav summed over ranks
    relax = _run(tmp_path, 2, scene, *sets, "--set", "driver.relax=yes", "--set", "output.prefix=r",
                 timeout=120)
    assert relax.returncode == 2
    assert relax.stderr.count("flecsph: error:") == 1  # rank 0 speaks
    assert "driver.relax on several ranks" in relax.stderr and "Traceback" not in relax.stderr
