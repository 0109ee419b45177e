"""The run explains itself: the ETA from recent steps, the end-of-run summary (wall
time, particle-steps per second, conservation drifts, files written), the thread
default, --quiet/--out/--threads, and output.formats (a second format as the run goes)."""

import math

import numpy as np
import pytest

from flecsph.drivers import hydro
from flecsph.drivers.hydro import StepRate, choose_threads, conservation_drifts, read_scalar_log


# -- the ETA --------------------------------------------------------------------

def _synthetic(slow_steps=5, slow=2.0, fast=0.1, dt=1e-3, upto=100):
    """Steps of wall time `slow` (compiling, the first evaluations) then `fast`."""
    walls = [slow] * slow_steps + [fast] * (upto - slow_steps)
    return walls, [dt] * upto


def test_the_eta_uses_the_recent_step_rate_not_the_run_average():
    walls, dts = _synthetic()
    rate = StepRate()
    for w, dt in zip(walls, dts):
        rate.update(w, dt)
    t, final = sum(dts), 1.0
    truth = (final - t) / 1e-3 * 0.1  # 900 steps of 0.1 s
    eta = rate.eta(final - t)
    assert abs(eta / truth - 1) < 0.01, (eta, truth)
    # the old estimate (elapsed x remaining fraction / fraction) is 2x off here
    elapsed = sum(walls)
    old = elapsed * (1 - t / final) / (t / final)
    assert old / truth > 1.9


def test_the_eta_follows_a_growing_time_step_and_counts_final_iteration():
    rate = StepRate()
    for k in range(50):  # a blast wave: dt grows, the wall per step stays
        rate.update(0.2, 1e-4 * (1 + k / 10))
    assert abs(rate.dt / (1e-4 * (1 + 49 / 10)) - 1) < 0.2  # the recent dt, not the mean (3.45e-4)
    assert rate.eta(1.0, remaining_steps=7) == pytest.approx(7 * 0.2)
    assert math.isnan(StepRate().eta(1.0))


# -- conservation drifts -----------------------------------------------------------

def test_drifts_from_the_first_and_last_rows():
    names = ["step", "time", "dt", "mass", "E_kin", "E_int", "E_tot", "p_x", "p_y", "L_z"]
    rows = np.array([[0, 0.0, 1e-3, 2.0, 0.0, 5.0, 5.0, 0.0, 0.0, 0.0],
                     [10, 0.1, 1e-3, 2.0, 1.0, 4.0, 5.0 + 5e-6, 3e-16, -4e-16, 1e-15],
                     [20, 0.2, 1e-3, 2.0, 0.25, 4.75, 5.0 - 1e-5, 3e-16, 4e-16, 2e-15]])
    d = conservation_drifts(names, rows, length_scale=0.5)
    assert d["mass"] == 0.0
    assert d["E_tot"] == pytest.approx(-2e-6, rel=1e-9)
    scale = math.sqrt(2 * 2.0 * 1.0)  # the largest sqrt(2 M E_kin) over the rows
    assert d["p"] == pytest.approx(5e-16 / scale, rel=1e-12)
    assert d["L"] == pytest.approx(2e-15 / (scale * 0.5), rel=1e-12)
    assert "L" not in conservation_drifts(names, rows)  # no length scale: no angular drift
    assert conservation_drifts(names, None) == {}


# -- threads -----------------------------------------------------------------------

@pytest.mark.parametrize("load, expected", [(0.0, 2), (0.4, 2), (0.6, 1), (1.2, 1), (7.0, 1)])
def test_the_default_threads_leave_the_loaded_cores(monkeypatch, load, expected):
    import numba
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 8)
    n, why = choose_threads(None, 100_000)
    assert n == expected
    assert why == f"2 cores, load {load:.2f}: {expected} free"


def test_requested_threads_win_within_numbas_ceiling(monkeypatch):
    import numba

    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 2)
    assert choose_threads(1) == (1, "--threads 1")
    assert choose_threads(8) == (2, "--threads 8 (capped at NUMBA_NUM_THREADS = 2)")
    assert choose_threads(None, 500) == (1, f"500 particles < {hydro.PARALLEL_MIN_PARTICLES}: serial loops")


# -- the command line ---------------------------------------------------------------

SOD = ("dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 100\nkernel = cubic_spline\n"
       "sph.eta = 1.2\nboundary.periodic_x = yes\ntime.final_time = 0.05\noutput.prefix = runs/sod\n"
       "output.h5data_every = 20\noutput.screen_every = 5\n")


def test_quiet_run_into_out_prints_only_the_summary(write, tmp_path, capsys):
    from flecsph.drivers.cli import main

    par = write(SOD)
    out = tmp_path / "results"
    assert main(["run", str(par), "--quiet", "--out", str(out), "--threads", "1"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    lines = cap.out.splitlines()
    assert len(lines) == 3, lines
    done, drift, wrote = lines
    assert done.startswith("flecsph: done: step ") and " t = 0.05: " in done
    assert "particle-steps/s after start-up" in done and "s wall (start-up " in done
    # the drifts are the scalar log's first and last rows
    names, rows = read_scalar_log(out / "runs" / "sod.scalars.dat")
    e = rows[:, names.index("E_tot")]
    assert drift.startswith(f"flecsph: drift, first to last row of {out / 'runs' / 'sod.scalars.dat'}: ")
    assert f"mass +0.00e+00, energy {(e[-1] - e[0]) / abs(e[0]):+.2e}, momentum " in drift
    steps = int(done.split("step ")[1].split(",")[0])
    n = steps // 20 + 1 + (steps % 20 != 0)
    index = out / "runs" / "sod.h5part"
    assert wrote == (f"flecsph: wrote {index} ({n} snapshots: {out / 'runs' / 'sod'}_00000..{n - 1:05d}.h5part), "
                     f"{out / 'runs' / 'sod.scalars.dat'}, {out / 'runs' / 'sod.checkpoint.h5'}, "
                     f"{out / 'runs' / 'sod.config.par'}, {out / 'runs' / 'sod.timings.json'}")
    for name in ("sod.h5part", "sod.scalars.dat", "sod.checkpoint.h5", "sod.config.par", "sod.timings.json"):
        assert (out / "runs" / name).is_file()
    assert not (tmp_path / "runs").exists()  # nothing beside the parameter file


def test_a_loud_run_prints_progress_with_eta_and_the_threads(write, tmp_path, capsys):
    from flecsph.drivers.cli import main

    assert main(["run", str(write(SOD)), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"flecsph: {tmp_path / 'run.par'}: driver hydro, dimension 1, output "
                             f"{tmp_path / 'o' / 'runs' / 'sod.h5part'}; ")
    assert " thread" in out[0]
    progress = [l for l in out if l.startswith("step ")]
    assert progress and all("ETA" in l for l in progress)
    assert out[-1].startswith("flecsph: phases (s): ")


@pytest.mark.parametrize("args, message", [
    (["--threads", "0"], "flecsph: error: --threads 0: must be at least 1"),
    (["--out", "FILE"], "flecsph: error: --out FILE: is a file, not a folder"),
])
def test_bad_threads_and_out_are_refused(write, tmp_path, capsys, monkeypatch, args, message):
    from flecsph.drivers.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("x")
    assert main(["run", str(write(SOD)), *args]) == 2
    assert capsys.readouterr().err.strip() == message
    assert not (tmp_path / "runs").exists()


def test_an_interrupted_run_names_out_and_threads_in_its_continue_command():
    import argparse

    from flecsph.drivers.cli import _continue_command

    args = argparse.Namespace(file="a.par", set=["x=1"], out="res", threads=2)
    assert _continue_command(args, "res/s.checkpoint.h5") == (
        "flecsph run a.par --set x=1 --out res --threads 2 --restart res/s.checkpoint.h5")


# -- output.formats -----------------------------------------------------------------

def _with_formats(cfg, formats):
    """The configuration with output.formats (until core/config.py has the key)."""
    out = cfg.output.model_copy(update={"formats": formats})
    return cfg.model_copy(update={"output": out})


def test_output_formats_write_vtk_beside_every_snapshot(tmp_path):
    from flecsph.core.config import dump_config, load_config
    from flecsph.core.io.snapshot import open as open_snapshot, steps
    from flecsph.drivers.hydro import Run
    from flecsph.plugins.formats.vtk import VTK

    cfg = _with_formats(load_config(text=SOD), ["h5part", "vtk", "csv"])
    run = Run(cfg, dump_config(cfg), directory=tmp_path, echo=None)
    run.execute()
    folder = tmp_path / "runs"
    n = len(steps(folder / "sod.h5part"))
    vtu = sorted(folder.glob("sod_*.vtu"))
    assert [p.name for p in vtu] == [f"sod_{k:05d}.vtu" for k in range(n)]
    assert len(list(folder.glob("sod_*.csv"))) == n
    # the series file lists every .vtu with the snapshot's physical time
    import xml.etree.ElementTree as ET

    rows = ET.parse(folder / "sod.pvd").getroot().findall("Collection/DataSet")
    assert [r.get("file") for r in rows] == [p.name for p in vtu]
    for k, r in enumerate(rows):
        assert float(r.get("timestep")) == open_snapshot(folder / "sod.h5part", k).time
    # the last .vtu holds the last snapshot's fields, bit for bit
    last = open_snapshot(folder / "sod.h5part", -1)
    back = VTK().read(vtu[-1])
    for name in ("rho", "u", "P", "h", "m"):
        assert np.array_equal(back[name], last[name]), name
    assert np.array_equal(back["x"][:, 0], last["x"][:, 0])
    files = run.files_written()
    assert f"{folder / 'sod'}_00000.vtu..{n - 1:05d}.vtu ({n} vtk files; series {folder / 'sod.pvd'})" in files
    assert f"{folder / 'sod'}_00000.csv..{n - 1:05d}.csv ({n} csv files)" in files


def test_an_unknown_output_format_is_refused_before_any_output(tmp_path):
    from flecsph.core.config import load_config
    from flecsph.core.errors import FlecsphError
    from flecsph.drivers.hydro import Run

    cfg = _with_formats(load_config(text=SOD), ["h5part", "vtkk"])
    with pytest.raises(FlecsphError) as info:
        Run(cfg, "", directory=tmp_path, echo=None)
    assert str(info.value) == ("output.formats: unknown format kind 'vtkk' (did you mean 'vtk'?); "
                               "installed formats: csv, gadget4, h5part, vtk")
    assert list(tmp_path.iterdir()) == []


def test_a_format_that_refuses_names_output_formats(tmp_path):
    """Gadget's box starts at 0: the Sod tube spans x < 0."""
    from flecsph.core.config import load_config
    from flecsph.core.errors import FlecsphError
    from flecsph.drivers.hydro import Run

    cfg = _with_formats(load_config(text=SOD), ["gadget4"])
    with pytest.raises(FlecsphError, match=r"^output.formats = gadget4: gadget4: .* spans x in \[-?[0-9.]+, "):
        Run(cfg, "", directory=tmp_path, echo=None).execute()
