"""A restart from a checkpoint reproduces the uninterrupted run bitwise."""

import numpy as np
import pytest

from flecsph.core.config import dump_config, load_config
from flecsph.core.io.h5part import read_snapshot
from flecsph.drivers.hydro import Run

BASE = """\
dimension = 1
generator = sodtube
generator.lattice_nx = 90
formulation = {formulation}
boundary.periodic_x = yes
time.final_time = 1.0
output.h5data_every = 0
output.scalar_every = 0
output.screen_every = 0
"""


@pytest.mark.parametrize("formulation,eos", [("standard", ""), ("thermokinetic", ""),
                                           ("thermokinetic", "eos = polytrope\neos.K = 1.0\n")])
def test_checkpoint_restart_is_bitwise(tmp_path, formulation, eos):
    """Both formulations, and a barotropic EOS (u = u(rho), not integrated)."""
    text = BASE.format(formulation=formulation) + eos
    full = load_config(text=text, overrides=["time.final_iteration=24"])
    a = Run(full, dump_config(full), directory=tmp_path / "a", echo=None)
    (tmp_path / "a").mkdir()
    sim_a = a.execute()

    first = load_config(text=text, overrides=["time.final_iteration=11"])
    (tmp_path / "b").mkdir()
    Run(first, dump_config(first), directory=tmp_path / "b", echo=None).execute()
    checkpoint = tmp_path / "b" / "output_data.checkpoint.h5"
    b = Run(full, dump_config(full), directory=tmp_path / "b", restart=checkpoint, echo=None)
    sim_b = b.execute()

    assert sim_b.step == sim_a.step == 24
    assert sim_b.t == sim_a.t
    names = ["x", "v", "u", "rho", "h", "P", "a", "id"] + (["e"] if formulation == "thermokinetic" else [])
    for name in names:
        assert np.array_equal(sim_a.p.fields[name], sim_b.p.fields[name]), name


def test_snapshots_by_time_hit_the_times_exactly(simulate):
    from flecsph.core.io.h5part import list_steps

    sim, run = simulate(BASE.format(formulation="standard").replace("time.final_time = 1.0", "time.final_time = 0.05"),
                        "output.h5data_dt=0.01")
    times = [read_snapshot(run.snapshot_path, s)[1].time for s in range(len(list_steps(run.snapshot_path)))]
    assert times[0] == 0.0
    assert np.allclose(times[1:], [0.01, 0.02, 0.03, 0.04, 0.05], rtol=0, atol=1e-15)


def test_a_run_starts_from_an_h5part_file(simulate, tmp_path):
    """initial_data = FILE reads the particles (and the box) a previous run wrote."""
    first, run = simulate(BASE.format(formulation="standard"), "time.final_iteration=5")
    text = BASE.format(formulation="standard") + f"initial_data = {run.snapshot_path}\n"
    second, _ = simulate(text.replace("generator = sodtube\n", "").replace("generator.lattice_nx = 90\n", ""),
                         "time.final_iteration=0")
    assert second.p.n == first.p.n
    assert np.array_equal(np.sort(second.p.id), np.sort(first.p.id))


def test_a_restart_appends_to_the_runs_snapshots(tmp_path):
    """Restarting into the same prefix keeps the snapshots up to the checkpoint and
    continues after them (it rewrote them from Step#0 before)."""
    from flecsph.core.io.h5part import list_steps

    text = BASE.format(formulation="standard").replace("output.h5data_every = 0", "output.h5data_every = 4")
    full = load_config(text=text, overrides=["time.final_iteration=24"])
    first = load_config(text=text, overrides=["time.final_iteration=11"])
    Run(first, dump_config(first), directory=tmp_path, echo=None).execute()
    out = tmp_path / "output_data.h5part"
    before = [read_snapshot(out, k)[1].iteration for k in range(len(list_steps(out)))]
    assert before == [0, 4, 8, 11]
    Run(full, dump_config(full), directory=tmp_path, restart=tmp_path / "output_data.checkpoint.h5",
        echo=None).execute()
    after = [read_snapshot(out, k)[1].iteration for k in range(len(list_steps(out)))]
    assert after == [0, 4, 8, 11, 12, 16, 20, 24]


# -- restart bookkeeping (issue 10, item 7) ----------------------------------

def _run(text, directory, *overrides, restart=None):
    cfg = load_config(text=text, overrides=list(overrides))
    directory.mkdir(exist_ok=True)
    run = Run(cfg, dump_config(cfg), directory=directory, restart=restart, echo=None)
    return run.execute(), run


def test_scalar_log_after_a_restart_equals_the_uninterrupted_one(tmp_path):
    """The first run logs rows 0, 5, 10 and its final 11; the restart from 11 drops
    row 11 and continues: the log is the uninterrupted run's, byte for byte (the
    rows after the restart iteration appeared twice before)."""
    text = BASE.format(formulation="standard").replace("output.scalar_every = 0", "output.scalar_every = 5")
    _run(text, tmp_path / "a", "time.final_iteration=24")
    _, first = _run(text, tmp_path / "b", "time.final_iteration=11")
    log = (tmp_path / "b" / "output_data.scalars.dat").read_text().splitlines()
    assert [int(float(r.split()[0])) for r in log[2:]] == [0, 5, 10, 11]
    _run(text, tmp_path / "b", "time.final_iteration=24", restart=first.checkpoint_path)
    full = (tmp_path / "a" / "output_data.scalars.dat").read_text()
    again = (tmp_path / "b" / "output_data.scalars.dat").read_text()
    assert [int(float(r.split()[0])) for r in again.splitlines()[2:]] == [0, 5, 10, 15, 20, 24]
    assert again == full


@pytest.mark.parametrize("setting, was, now", [
    ("formulation = thermokinetic", "formulation = standard, energy = internal",
     "formulation = thermokinetic, energy = total"),
    ("eos = polytrope", "eos = ideal", "eos = polytrope"),
])
def test_a_checkpoint_restarts_only_under_its_own_formulation_and_eos(tmp_path, setting, was, now):
    from flecsph.core.errors import FlecsphError

    text = BASE.format(formulation="standard")
    _, first = _run(text, tmp_path, "time.final_iteration=3")
    other = text.replace("formulation = standard", setting) if setting.startswith("formulation") \
        else text + setting + "\n"
    cfg = load_config(text=other, overrides=["time.final_iteration=6"])
    with pytest.raises(FlecsphError) as info:
        Run(cfg, dump_config(cfg), directory=tmp_path, restart=first.checkpoint_path, echo=None)
    key = setting.split(" =")[0]
    assert str(info.value) == (
        f"--restart {first.checkpoint_path}: the checkpoint was written with {was}, but this run "
        f"has {now}: a checkpoint continues only the run that wrote it (select "
        f"{was.split(',')[0] if key == 'formulation' else was}, or start anew from one of its "
        "snapshots with initial_data = FILE)")


def test_a_checkpoint_records_its_kinds(tmp_path):
    from flecsph.core.io.checkpoint import read_checkpoint

    _, run = _run(BASE.format(formulation="thermokinetic"), tmp_path, "time.final_iteration=2")
    _, state = read_checkpoint(run.checkpoint_path)
    assert (state["formulation"], state["energy"], state["eos"]) == ("thermokinetic", "total", "ideal")


def test_nan_time_in_the_state_is_a_run_failure_not_a_hang(tmp_path):
    """The reader refuses a checkpoint with time = NaN (it ran forever writing NaN-time
    snapshots); the driver's loop refuses a non-finite t too, whatever gave it."""
    from flecsph.drivers.hydro import RunFailure

    text = BASE.format(formulation="standard")
    _, first = _run(text, tmp_path / "a", "time.final_iteration=3")
    cfg = load_config(text=text, overrides=["time.final_iteration=6"])
    run = Run(cfg, dump_config(cfg), directory=tmp_path / "a", restart=first.checkpoint_path, echo=None)
    run.state["time"] = float("nan")
    with pytest.raises(RunFailure, match=r"^step 3: the time t = nan is not finite$"):
        run.execute()


GRAVITY = """\
dimension = 3
driver = hydro_gravity
initial_data = ball.h5part
kernel = wendland_c4
eos = ideal
eos.gamma = 1.6666666666666667
viscosity = monaghan
gravity.G = 1.0
gravity.theta = 0.5
formulation = {formulation}
time.final_time = 5.0
output.screen_every = 0
output.h5data_every = 0
output.scalar_every = 1
output.prefix = ball
"""


@pytest.mark.parametrize("formulation", ["standard", "thermokinetic"])
def test_hydro_gravity_scalars_after_a_restart_equal_the_uninterrupted_run(tmp_path, formulation):
    """E_grav is stored in the checkpoint: the first row after a restart (step 5) had
    E_grav = 0 and a wrong E_tot.  The restarted log equals the uninterrupted one."""
    from flecsph.core.io.h5part import SnapshotWriter
    from flecsph.drivers.hydro_gravity import HydroGravityRun
    from flecsph.plugins.generators.lattice import sphere
    from flecsph.core.particles import Particles

    text = GRAVITY.format(formulation=formulation)
    cfg = load_config(text=text.replace("initial_data = ball.h5part\n", ""))
    x = sphere((0.0, 0.0, 0.0), 1.0, 0.2, jitter=0.1, seed=3).x
    x = x - x.mean(axis=0)
    p = Particles(len(x), 3)
    p.x = x
    p.m = np.full(p.n, 1.0 / p.n)
    p.rho = np.full(p.n, 1.0 / (4.0 / 3.0 * np.pi))
    p.u = np.full(p.n, 0.05)
    p.h = cfg.sph.eta * cfg.component("kernel").width(3) * (p.m / p.rho) ** (1 / 3)
    SnapshotWriter(tmp_path / "ball.h5part", 3, {}).write(p, step=0, time=0.0, dt=0.0)

    def run(where, steps, restart=None):
        where.mkdir(exist_ok=True)
        c = load_config(text=text.replace("ball.h5part", str(tmp_path / "ball.h5part")),
                        overrides=[f"time.final_iteration={steps}"])
        r = HydroGravityRun(c, dump_config(c), directory=where, restart=restart, echo=None)
        return r.execute(), r

    run(tmp_path / "a", 10)
    _, first = run(tmp_path / "b", 5)
    run(tmp_path / "b", 10, restart=first.checkpoint_path)
    full = (tmp_path / "a" / "ball.scalars.dat").read_text().splitlines()
    again = (tmp_path / "b" / "ball.scalars.dat").read_text().splitlines()
    header = full[0].lstrip("#").split()
    assert "E_grav" in header and "E_tot" in header
    assert len(full) == len(again) == 2 + 11
    row5 = dict(zip(header, map(float, again[2 + 5].split())))  # the restart's first row
    assert row5["step"] == 5 and row5["E_grav"] < 0
    assert again == full


SIGNALLED = """\
dimension = 1
generator = sodtube
generator.lattice_nx = 480
boundary.periodic_x = yes
time.final_time = 1.0
output.prefix = sig
output.h5data_every = 50
output.scalar_every = 5
output.screen_every = 1
"""


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_a_signal_stops_at_the_end_of_a_step_with_a_checkpoint_and_the_restart_is_bitwise(
        tmp_path, write, signame):
    """SIGTERM (SIGINT) mid-run: the run ends its step, writes a snapshot and a
    checkpoint, prints how to continue and exits 128 + N; the restart from that
    checkpoint ends bitwise equal to an uninterrupted run (state and scalar log)."""
    import os
    import re
    import signal
    import subprocess
    import sys

    from flecsph.core.io.checkpoint import read_checkpoint
    from flecsph.core.io.h5part import list_steps

    par = write(SIGNALLED, "sig.par")
    cmd = [sys.executable, "-c", "import sys; from flecsph.drivers.cli import main; sys.exit(main())"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*cmd, "run", str(par.name)], cwd=tmp_path, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for line in proc.stdout:  # the progress lines: send the signal a few steps in
            if re.match(r"step\s+5\s", line):
                proc.send_signal(getattr(signal, signame))
                break
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    signum = getattr(signal, signame)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err
    line, = err.splitlines()
    m = re.fullmatch(rf"flecsph: interrupted by {signame} at step (\d+), t = (\S+): checkpoint "
                     r"sig\.checkpoint\.h5; continue with: flecsph run sig\.par --restart sig\.checkpoint\.h5",
                     line)
    assert m, line
    stopped = int(m.group(1))
    assert 5 <= stopped < 300  # mid-run (the whole run is 700 steps)
    particles, state = read_checkpoint(tmp_path / "sig.checkpoint.h5")
    assert state["step"] == stopped and float(m.group(2)) == pytest.approx(state["time"], rel=1e-5)
    last = read_snapshot(tmp_path / "sig.h5part", len(list_steps(tmp_path / "sig.h5part")) - 1)[1]
    assert last.iteration == stopped  # the snapshot of the step it stopped at

    end = stopped + 25
    res = subprocess.run([*cmd, "run", "sig.par", "--set", f"time.final_iteration={end}", "--restart",
                          "sig.checkpoint.h5"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    cfg = load_config(text=SIGNALLED, overrides=[f"time.final_iteration={end}", "output.screen_every=0"])
    (tmp_path / "ref").mkdir()
    ref = Run(cfg, dump_config(cfg), directory=tmp_path / "ref", echo=None)
    sim = ref.execute()
    again, state = read_checkpoint(tmp_path / "sig.checkpoint.h5")
    assert state["step"] == sim.step == end and state["time"] == sim.t
    for name in ("x", "v", "u", "rho", "h", "P", "a", "id"):
        assert np.array_equal(again.fields[name], sim.p.fields[name]), name
    assert (tmp_path / "sig.scalars.dat").read_text() == (tmp_path / "ref" / "sig.scalars.dat").read_text()
