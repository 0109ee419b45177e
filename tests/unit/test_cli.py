"""The command line: list, describe, schema, check, run; errors without tracebacks."""

import json
import sys
import numpy as np

import pytest

from flecsph.drivers.cli import main


def test_list_all_and_one_slot(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for kind in ("wendland_c4", "ideal", "white_dwarf", "monaghan", "sodtube"):
        assert kind in out
    assert "flecsph 0.1.0" in out  # the providing distribution
    assert main(["list", "kernels"]) == 0
    out = capsys.readouterr().out
    assert "cubic_spline" in out and "ideal" not in out


def test_list_compiles_nothing_in_a_fresh_process():
    code = ("import sys; from flecsph.drivers.cli import main; main(['list']); "
            "print('NUMBA' if 'numba' in sys.modules else 'CLEAN')")
    import subprocess
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().endswith("CLEAN")


def test_describe_shows_options_with_bounds_and_citation(capsys):
    assert main(["describe", "viscosity", "monaghan"]) == 0
    out = capsys.readouterr().out
    assert "alpha" in out and "beta" in out and "epsilon" in out
    assert ">= 0.0" in out and "Monaghan" in out and "citation" in out
    assert main(["describe", "kernels", "sinc"]) == 0


def test_schema_is_json_of_the_whole_file(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert "kernel" in schema["properties"] and "dimension" in schema["required"]


def test_check_prints_the_resolved_configuration(write, capsys):
    path = write("dimension = 2\nkernel = cubic_spline\n")
    assert main(["check", str(path), "--set", "eos.gamma=1.6"]) == 0
    out = capsys.readouterr().out
    assert "kernel = cubic_spline" in out and "eos.gamma = 1.6" in out and "tree.curve = morton" in out


@pytest.mark.parametrize("args, message", [
    (["describe", "kernel", "nope"], "unknown kernel kind 'nope'"),
    (["describe", "kernal", "x"], "unknown slot 'kernal'"),
    (["list", "generatorz"], "unknown slot 'generatorz'"),
])
def test_errors_are_messages(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("flecsph: error: ") and message in err


def test_bad_file_reaches_the_user_without_traceback(write, run_cli):
    path = write("dimension = 1\neos.gamma = fast\n")
    res = run_cli("check", str(path))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert "run.par:2: eos.gamma = 'fast'" in res.stderr
    res = run_cli("run", str(path.parent / "missing.par"))
    assert res.returncode == 2 and "no such parameter file" in res.stderr and "Traceback" not in res.stderr


def test_run_validates_before_writing_anything(write, run_cli, tmp_path):
    path = write("dimension = 1\ngenerator = sodtube\noutput.prefix = never\ntime.final_tim = 1\n")
    res = run_cli("run", str(path), cwd=tmp_path)
    assert res.returncode == 2 and "did you mean 'time.final_time'" in res.stderr
    assert not list(tmp_path.glob("never*"))


@pytest.mark.parametrize("setting, message", [
    ("time.final_time=nan", "time.final_time: Input should be a finite number"),
    ("time.final_time=inf", "time.final_time: Input should be a finite number"),
    ("time.final_time=-1", "--set: time.final_time = '-1'"),
    ("time.final_iteration=-0", None),
])
def test_times_that_cannot_end_are_refused(write, capsys, setting, message):
    path = write("dimension = 1\ngenerator = sodtube\ntime.initial_iteration = 5\n")
    if message is None:  # final_iteration 0 before initial_iteration 5
        message = "time.final_iteration = 0 must not be before time.initial_iteration = 5"
    assert main(["check", str(path), "--set", setting]) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_run_makes_the_output_folder_and_keeps_the_last_snapshots_message_honest(write, run_cli, tmp_path):
    path = write("dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 150\n"
                 "boundary.periodic_x = yes\noutput.prefix = out/sub/sod\ntime.final_iteration = 2\n")
    res = run_cli("run", str(path), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "sub" / "sod.h5part").exists()
    assert (tmp_path / "out" / "sub" / "sod.config.par").exists()
    # a bad mass in the initial data: refused before anything is written, naming the particle
    import h5py

    snap = tmp_path / "out" / "sub" / "sod_00000.h5part"
    with h5py.File(snap, "r+") as f:
        f["Step#0/m"][3] = -1.0
    bad = write(f"dimension = 1\ninitial_data = {snap}\nboundary.periodic_x = yes\n"
                "output.prefix = neg\ntime.final_iteration = 2\n", name="neg.par")
    res = run_cli("run", str(bad), cwd=tmp_path)
    assert res.returncode == 2 and "has mass -1.0" in res.stderr and "Traceback" not in res.stderr
    assert not list(tmp_path.glob("neg.*h5*")) and not (tmp_path / "neg.config.par").exists()
    # a restart from a run of another dimension
    other = write("dimension = 2\ngenerator = sedov\ngenerator.lattice_nx = 8\n"
                  "boundary.periodic_x = yes\nboundary.periodic_y = yes\n", name="two.par")
    res = run_cli("run", str(other), "--restart", str(tmp_path / "out" / "sub" / "sod.checkpoint.h5"),
                  cwd=tmp_path)
    assert res.returncode == 2 and "its particles are 1D" in res.stderr and "Traceback" not in res.stderr


def test_bench_refuses_bad_threads_and_out(tmp_path, capsys):
    assert main(["bench", "--threads", "0", "--dry-run"]) == 2
    assert "--threads 0: must be at least 1" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["bench", "--out", str(f), "--dry-run"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("dimension = 1\ndriver = hydro_gravity\n", "run.par:1: dimension = '1': dimension: driver hydro_gravity: self-gravity is 3D only"),
    ("dimension = 3\ndriver = hydro_gravity\nboundary.periodic_x = yes\n", "run.par:3: boundary.periodic_x"),
    ("dimension = 2\nforce = uniform_gravity\nforce.uniform_gravity.axis = z\n", "run.par:3: force.uniform_gravity.axis"),
    ("dimension = 1\ninitial_data = nowhere.h5part\n", "initial_data = nowhere.h5part: no such file"),
])
def test_check_refuses_what_run_would_refuse(write, capsys, text, message):
    assert main(["check", str(write(text))]) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_every_line_of_an_error_gets_the_prefix_and_file_text_is_escaped(write, capsys, monkeypatch):
    """A multi-line message had the prefix on its first line only; a name read from a
    file reached the terminal raw (escape sequences)."""
    from flecsph.core.errors import FlecsphError
    from flecsph.drivers import cli

    def bad(args):
        raise FlecsphError("first problem\nsecond: dataset 'x\x1b[2J' \u202eevil")

    monkeypatch.setattr(cli, "_load", bad)
    assert main(["check", str(write("dimension = 1\n"))]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "flecsph: error: first problem",
        "flecsph: error: second: dataset 'x\\x1b[2J' \\u202eevil",
    ]


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_a_signal_outside_a_run_stops_at_once_with_a_message(write, capsys, monkeypatch, signame):
    """SIGTERM exited with no message; no traceback for SIGINT either."""
    import os
    import signal
    import time

    from flecsph.drivers import cli

    def slow(args):
        os.kill(os.getpid(), getattr(signal, signame))
        time.sleep(5)
        raise AssertionError("not stopped")

    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(cli, "_load", slow)
    assert main(["check", str(write("dimension = 1\n"))]) == 128 + getattr(signal, signame)
    assert capsys.readouterr().err == f"flecsph: interrupted by {signame}: stopped at once, no checkpoint written\n"
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before  # restored


def test_a_run_failure_names_where_the_failing_state_is(write, run_cli, tmp_path):
    path = write("dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 150\nboundary.periodic_x = yes\n"
                 "output.prefix = f\ntime.final_iteration = 2\nsph.smoothing_length = 2.0\n")
    res = run_cli("run", str(path), cwd=tmp_path)
    assert res.returncode == 3 and "Traceback" not in res.stderr
    first, second = res.stderr.splitlines()
    assert first.startswith("flecsph: run failed: initial data: ")
    assert second == "flecsph: no snapshot was written; the failing state is in f.failed.h5part"
    assert (tmp_path / "f.failed.h5part").exists()


# -- describe: core sections ----------------------------------------------------------

@pytest.mark.parametrize("section", ["time", "output", "input", "sph", "tree", "boundary", "gravity"])
def test_describe_a_core_section_lists_every_option_from_its_model(section, capsys):
    from flecsph.core.config import SECTIONS

    assert main(["describe", section]) == 0
    out = capsys.readouterr().out.splitlines()
    model = SECTIONS[section]
    assert out[0] == f"section {section}: {model.__doc__.strip().splitlines()[0]}"
    assert out[1] == f"  options (set as {section}.<option> = value):"
    rows = {line.split()[0]: line for line in out[3:]}
    assert sorted(rows) == sorted(f"{section}.{k}" for k in model.model_fields)
    for key, info in model.model_fields.items():
        assert (info.description or "") in rows[f"{section}.{key}"]


def test_describe_section_shows_types_defaults_and_bounds(capsys):
    assert main(["describe", "time"]) == 0
    out = capsys.readouterr().out
    row = next(l for l in out.splitlines() if l.split()[0] == "time.cfl_factor")
    assert row.split()[1:4] == ["float", "0.3", ">="] and ">= 0.0001, <= 2.0" in row
    row = next(l for l in out.splitlines() if l.split()[0] == "time.final_iteration")
    assert "int or None  None" in row
    assert main(["describe", "tree"]) == 0
    row = next(l for l in capsys.readouterr().out.splitlines() if l.split()[0] == "tree.curve")
    assert "morton|hilbert  'morton'" in row


@pytest.mark.parametrize("args, message", [
    (["describe", "tim"], "flecsph: error: unknown slot 'tim' (did you mean 'time'?), nor a section; "
                          "slots: kernel, eos, viscosity, formulation, force, generator, driver, format; "
                          "sections: time, output, input, sph, tree, boundary, gravity"),
    (["describe", "time", "x"], "flecsph: error: describe time: a section has no kinds (flecsph describe time)"),
    (["describe", "eos"], "flecsph: error: describe eos: name a kind (flecsph describe eos KIND); "
                          "installed eos kinds: "),
])
def test_describe_refusals_say_what_to_type(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and len(err.splitlines()) == 1, err


# -- compare: the plots ------------------------------------------------------------------

def _run(write, tmp_path, text, name):
    assert main(["run", str(write(text, name=f"{name}.par")), "--quiet", "--out", str(tmp_path)]) == 0
    return tmp_path / f"{name}.h5part"


def test_sedov_compare_plot_has_a_fine_exact_curve_and_log_axes(write, tmp_path, capsys):
    from flecsph.drivers.compare import FINE_POINTS, compare_snapshot, profile_figure

    snap = _run(write, tmp_path, "dimension = 2\ngenerator = sedov\ngenerator.lattice_nx = 24\n"
                "boundary.periodic_x = yes\nboundary.periodic_y = yes\ntime.final_time = 0.02\n"
                "output.prefix = sedov\n", "sedov")
    errors, data = compare_snapshot(snap)
    fine = data["fine"]
    assert fine["coord"].size == FINE_POINTS and fine["coord"][0] == 0.0
    assert fine["coord"][-1] == data["coord"].max()
    fig = profile_figure(data)
    axes = fig.axes
    assert [ax.get_yscale() for ax in axes] == ["linear", "linear", "log", "log"]  # rho v P u
    for ax, field in zip(axes, ("rho", "v", "P", "u")):
        exact = [l for l in ax.get_lines() if l.get_label() == "exact"]
        assert len(exact) == 1 and exact[0].get_xdata().size == FINE_POINTS
        assert ax.get_title(loc="right") == f"L1 = {errors[field]:.3e}"
    title = fig._suptitle.get_text()
    assert title.startswith(f"sedov: t = {data['time']:.4g}, N = 576, 2D, spacing (m/rho)^(1/D) = ")
    assert "median h = " in title
    # the fine curve reaches the strong-shock jump (gamma+1)/(gamma-1) = 6 (within 3%: the
    # profile is steep behind the shock); sampled at the particles (the old curve) it fell short
    peak = np.nanmax(fine["exact"]["rho"])
    assert 0.97 * 6.0 < peak <= 6.0
    assert np.max(data["exact"]["rho"]) < 0.9 * peak
    assert main(["compare", str(snap), "--plot", str(tmp_path / "s.png")]) == 0
    out = capsys.readouterr().out
    assert "N = 576" in out and "all 576 particles compared (the exact solution holds everywhere)" in out
    assert (tmp_path / "s.png").stat().st_size > 20_000


def test_sod_compare_plot_says_which_particles_are_compared(write, tmp_path, monkeypatch):
    from flecsph.drivers import compare

    snap = _run(write, tmp_path, "dimension = 1\ngenerator = sodtube\ngenerator.lattice_nx = 100\n"
                "kernel = cubic_spline\nsph.eta = 1.2\nboundary.periodic_x = yes\ntime.final_time = 0.05\n"
                "output.prefix = sod\n", "sod")
    errors, data = compare.compare_snapshot(snap)
    fig = compare.profile_figure(data)
    texts = [t.get_text() for t in fig.texts]
    assert data["why"] in texts
    assert data["why"] == f"all {data['n']} particles compared (the exact solution holds everywhere)"
    assert fig.axes[0].get_yscale() == "linear" and fig.axes[3].get_yscale() == "linear"
    # part of the particles outside the reference's window: they are drawn grey and named
    mask = data["mask"].copy()
    mask[: mask.size // 3] = False
    data["mask"] = mask
    data["why"] = compare._why_left_out(type("G", (), {"name": "sodtube"})(), mask, "x")
    assert data["why"].startswith(f"{int(mask.sum())} of {mask.size} particles compared: the reference is "
                                  "the two interfaces' Riemann solutions, valid until their waves meet")
    fig = compare.profile_figure(data)
    grey = [l for l in fig.axes[0].get_lines() if l.get_label() == "not compared"]
    assert len(grey) == 1 and grey[0].get_xdata().size == mask.size // 3
