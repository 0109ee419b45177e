"""The Python API (flecsph.Simulation): from a file or a dict, step, run(until=), the
particles, callbacks, changing the state; the same run as the command line, bit for bit."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import flecsph
from flecsph.core.errors import FlecsphError

ROOT = Path(__file__).resolve().parents[2]

SOD = ("dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 100\nkernel = cubic_spline\n"
       "sph.eta = 1.2\nboundary.periodic_x = yes\ntime.final_time = 0.05\noutput.prefix = sod\n"
       "output.h5data_every = 20\noutput.screen_every = 0\n")


def _last_step(index):
    """Every dataset of the last snapshot of an H5part index, as numpy arrays."""
    with h5py.File(index, "r") as f:
        last = sorted(f, key=lambda k: int(k.split("#")[1]))[-1]
        g = f[last]
        return {k: g[k][()] for k in g}, dict(g.attrs)


def test_import_flecsph_loads_neither_numba_nor_h5py():
    code = ("import sys, flecsph; flecsph.Simulation; "
            "print(sorted(m for m in ('numba', 'h5py') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_a_sod_run_through_the_api_equals_the_cli_run_bit_for_bit(tmp_path, write):
    from flecsph.drivers.cli import main

    par = write(SOD)
    assert main(["run", str(par), "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    sim = flecsph.Simulation.from_file(par, directory=tmp_path / "api")
    sim.run()
    assert sim.done and sim.t == 0.05
    cli, cli_attrs = _last_step(tmp_path / "cli" / "sod.h5part")
    api, api_attrs = _last_step(tmp_path / "api" / "sod.h5part")
    assert sorted(cli) == sorted(api)
    for name in cli:
        assert np.array_equal(cli[name], api[name]), name  # bitwise: same doubles
    assert cli_attrs["iteration"] == api_attrs["iteration"] == sim.iteration
    # the scalar log, written with 17 digits, is the same text
    assert (tmp_path / "cli" / "sod.scalars.dat").read_bytes() == (tmp_path / "api" / "sod.scalars.dat").read_bytes()
    # the live particles are the last snapshot's
    p = sim.particles
    assert np.array_equal(p.rho, api["rho"]) and np.array_equal(p.x[:, 0], api["x"])


def test_from_dict_step_run_until_callbacks_and_exact_mass(tmp_path):
    sim = flecsph.Simulation.from_dict(
        {"dimension": 1, "generator": {"kind": "sodtube", "lattice_nx": 100}, "kernel": "cubic_spline",
         "sph": {"eta": 1.2}, "boundary": {"periodic_x": True}, "time": {"final_time": 0.05},
         "output": {"prefix": "run/d", "screen_every": 0}}, directory=tmp_path)
    assert sim.config.generator.lattice_nx == 100 and sim.config.boundary.periodic_x is True
    p0 = sim.particles
    order = np.argsort(p0.id)
    m0, ids0 = p0.m[order].copy(), p0.id[order].copy()
    seen = []
    sim.on_step(lambda s: seen.append((s.iteration, s.t)))
    sim.step()
    assert sim.iteration == 1 and seen == [(1, sim.t)] and 0 < sim.t < 0.05
    sim.step(3)
    assert sim.iteration == 4 and [s[0] for s in seen] == [1, 2, 3, 4]
    sim.run(until=0.02)
    assert sim.t == 0.02  # the last step ends at `until` exactly
    assert not sim.done and seen[-1] == (sim.iteration, 0.02)
    sim.run()
    assert sim.done and sim.t == 0.05 and len(seen) == sim.iteration
    p = sim.particles
    o = np.argsort(p.id)
    assert np.array_equal(p.id[o], ids0)
    assert np.array_equal(p.m[o], m0)  # SPH particles keep their masses: exactly
    assert (tmp_path / "run" / "d.h5part").exists() and (tmp_path / "run" / "d.checkpoint.h5").exists()
    s = sim.summary()
    assert s["steps"] == sim.iteration and s["particles"] == p.n
    assert s["drifts"]["mass"] == 0.0 and abs(s["drifts"]["E_tot"]) < 1e-3
    with pytest.raises(FlecsphError, match=r"step\(\): the run has ended \(step \d+, t = 0.05\)"):
        sim.step()


def test_changing_the_particles_then_changed_evaluates_the_new_state(tmp_path):
    sim = flecsph.Simulation.from_dict(
        {"dimension": 1, "generator": "sodtube", "generator.lattice_nx": 100, "boundary.periodic_x": True,
         "eos": {"kind": "ideal", "gamma": 1.4}, "time.final_time": 0.05,
         "output": {"prefix": "c", "screen_every": 0}}, directory=tmp_path)
    sim.step()
    p = sim.particles
    p.u[:] = 2.0 * p.u
    sim.changed()
    p = sim.particles
    np.testing.assert_allclose(p.P, 0.4 * p.rho * p.u, rtol=1e-14)  # the EOS saw the new u
    e0 = sim.scalars()["E_int"]
    sim.step()
    assert abs(sim.scalars()["E_int"] / e0 - 1) < 0.05  # went on from the doubled energy
    sim.close()
    assert sim.done and (tmp_path / "c.checkpoint.h5").exists()


def test_errors_name_the_key(tmp_path):
    with pytest.raises(FlecsphError, match=r"<dict>:2: eos.gamma = 'fast'"):
        flecsph.Simulation.from_dict({"dimension": 1, "eos.gamma": "fast"}, directory=tmp_path)
    with pytest.raises(FlecsphError, match=r"initial_data = nowhere.h5part: no such file"):
        flecsph.Simulation.from_dict({"dimension": 1, "initial_data": "nowhere.h5part"}, directory=tmp_path)


def test_two_simulations_on_one_prefix_the_second_is_refused(tmp_path):
    from flecsph.core.io.lock import OutputBusyError

    spec = {"dimension": 1, "generator": "sodtube", "generator.lattice_nx": 100,
            "boundary.periodic_x": True, "output.prefix": "same", "output.screen_every": 0}
    with flecsph.Simulation.from_dict(spec, directory=tmp_path) as one:
        one.step()
        two = flecsph.Simulation.from_dict(spec, directory=tmp_path)
        with pytest.raises(OutputBusyError, match=r"output prefix .*same.* is in use by pid"):
            two.step()
    assert one.done


def test_the_quickstart_notebook_runs(tmp_path):
    """examples/notebooks/quickstart.ipynb executes top to bottom (CI: nbclient)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(ROOT / "examples" / "notebooks" / "quickstart.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "L1(rho) =" in outputs
    l1 = float(outputs.split("L1(rho) =")[1].split()[0])
    assert l1 < 0.05  # the tiny tube is close to the exact solution (measured in the notebook)
    assert (tmp_path / "sod_rho.png").stat().st_size > 10_000
