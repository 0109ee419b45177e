"""FleCSPH's own parameter files, unchanged: every one validates, the runnable ones run.

``tests/data/flecsph/samples/`` holds copies of FleCSPH's 24 sample parameter files (its
``data/*.par``, the 1D Sod integration tests, the white-dwarf tool chain
``wdID/*.par``; sources in its README).  FleCSPH picks dimension and generator by
executable (``sedov_3d_generator``, ``hydro_2d``, ...); flecsph by
``--set dimension=D --set generator=KIND``: each case names the executable's.
Files of an evolution executable (``hydro``, ``newtonian``) read their initial data
from the file a generator file wrote (``initial_data_prefix``): they run after it,
with ``--set initial_data=<prefix>.h5part``.

The adapted files kh.par, noh.par, rt.par, sedov.par, sodtube.par (FleCSPH syntax,
older flecsph tests) run unchanged too.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

from flecsph.core.io.h5part import list_steps, read_snapshot

DATA = Path(__file__).resolve().parents[1] / "data" / "flecsph"
#: FleCSPH's 24 sample files (a folder of their own: tests/fuzz seeds from the files above it)
SAMPLES_DIR = DATA / "samples"

#: file, dimension, generator of its FleCSPH executable, the generator file it continues (or None)
SAMPLES = [
    ("KH_2d.par", 2, "kelvin_helmholtz", None),          # KH_2d_generator, hydro_2d
    ("KH_3d.par", 3, "kelvin_helmholtz", None),          # KH_3d_generator, hydro_3d
    ("RT_2d.par", 2, "rayleigh_taylor", None),           # RT_2d_generator, hydro_2d
    ("RT_3d.par", 3, "rayleigh_taylor", None),           # RT_3d_generator, hydro_3d
    ("collapse_nx10.par", 3, "collapse", None),          # collapse_3d_generator, newtonian_3d
    ("implosion_nx20.par", 2, "implosion", None),        # implosion_2d_generator, hydro_2d
    ("mesa_nx20.par", 3, "sedov", None),                 # sedov_3d_generator, hydro_3d
    ("noh_nx20.par", 2, "noh", None),                    # noh_2d_generator, hydro_2d
    ("sedov_nx20.par", 2, "sedov", None),                # sedov_2d_generator, hydro_2d
    ("sodtube_init_2d.par", 2, "sodtube", None),         # sodtube_2d_generator
    ("sodtube_evol_2d.par", 2, "sodtube", "sodtube_init_2d.par"),  # hydro_2d
    ("sodtube_init_3d.par", 3, "sodtube", None),         # sodtube_3d_generator
    ("sodtube_evol_3d.par", 3, "sodtube", "sodtube_init_3d.par"),  # hydro_3d
    ("sodtube_t1_n100.par", 1, "sodtube", None),         # sodtube_1d_generator, hydro_1d
    ("wind_tunnel_airfoil.par", 2, "wind_tunnel", None),  # wtunnel_2d_generator, hydro_2d
    ("wvt_nx20.par", 3, "wvt", None),                    # sedov_3d_generator, wvt_3d
    ("sod_test1_n10000.par", 1, "sodtube", None),        # tools/integration_test: sodtube_1d, hydro_1d
    ("sod_test2_n10000.par", 1, "sodtube", None),
    ("sod_test3_n10000.par", 1, "sodtube", None),
    ("sod_test4_n10000.par", 1, "sodtube", None),
    ("sod_test5_n10000.par", 1, "sodtube", None),
    ("wdID/initial.par", 3, "sedov", None),              # sedov_3d_generator
    ("wdID/relaxation.par", 3, "sedov", "wdID/initial.par"),     # hydro_3d
    ("wdID/evolution.par", 3, "sedov", "wdID/relaxation.par"),   # newtonian_3d
]
#: a few steps of these run in the default suite (small); the rest are slow
QUICK = {"sodtube_t1_n100.par", "sedov_nx20.par", "noh_nx20.par", "implosion_nx20.par",
         "sod_test5_n10000.par", "wind_tunnel_airfoil.par", "KH_2d.par", "RT_2d.par", "collapse_nx10.par"}


def _copy(tmp_path, name):
    """The sample (and, for the wdID chain, its profile table) in a fresh folder, as FleCSPH
    is run: from the folder of its files (relative paths are the folder's)."""
    src = SAMPLES_DIR / name
    shutil.copy(src, tmp_path / src.name)
    if name.startswith("wdID/"):
        shutil.copy(SAMPLES_DIR / "wdID" / "wd_radial_profile_rho01e7.dat", tmp_path)
    return tmp_path / src.name


def _sets(dim, generator):
    return ["--set", f"dimension={dim}"] + (["--set", f"generator={generator}"] if generator else [])


def test_all_24_samples_are_shipped():
    assert len(SAMPLES) == 24
    for name, *_ in SAMPLES:
        assert (SAMPLES_DIR / name).is_file(), name
    assert "laristra/flecsph" in (DATA / "README.md").read_text()


def _tiny_initial_data(tmp_path, run_cli, dim) -> str:
    """A small H5part file of dimension ``dim`` (what an evolution executable reads)."""
    (tmp_path / "tiny.par").write_text(f"dimension = {dim}\ngenerator = sedov\ngenerator.lattice_nx = 6\n"
                                       "output.initial_data_prefix = tiny\noutput.prefix = tiny_run\n")
    res = run_cli("generate", "tiny.par", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    return "tiny.h5part"


@pytest.mark.parametrize("name, dim, generator, after", SAMPLES, ids=[s[0] for s in SAMPLES])
def test_sample_validates_with_flecsph_check(tmp_path, run_cli, name, dim, generator, after):
    """A generator's file (and one a FleCSPH executable runs after generating) with the
    generator of its executable; an evolution executable's file (hydro, newtonian after
    a generator file) with initial data from a file, as it runs."""
    path = _copy(tmp_path, name)
    if after is None:
        res = run_cli("check", path.name, *_sets(dim, generator), cwd=tmp_path)
    else:
        data = _tiny_initial_data(tmp_path, run_cli, dim)
        res = run_cli("check", path.name, "--set", f"dimension={dim}", "--set", f"initial_data={data}",
                      cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert f"dimension = {dim}\n" in res.stdout
    assert (f"generator = {generator}\n" in res.stdout) if after is None else ("initial_data = " in res.stdout)
    # no FleCSPH key of the file is refused; warnings (unused keys) are prefixed lines
    assert "error" not in res.stderr


def _key(path: Path, key: str, default: str) -> str:
    for line in path.read_text().splitlines():
        k, _, value = line.split("#")[0].partition("=")
        if k.strip() == key:
            return value.strip().strip("'\"")
    return default


def _run(run_cli, tmp_path, name, dim, generator, extra=()):
    path = _copy(tmp_path, name)
    last = int(_key(path, "initial_iteration", "0")) + 2  # two steps (evolution.par starts at 300000)
    res = run_cli("run", path.name, *_sets(dim, generator), "--set", f"time.final_iteration={last}",
                  "--set", "output.screen_every=0", *extra, cwd=tmp_path)
    return path, res


def _initial_data_prefix(path: Path) -> str:
    for line in path.read_text().splitlines():
        key, _, value = line.split("#")[0].partition("=")
        if key.strip() == "initial_data_prefix":
            return value.strip().strip("'\"")
    raise AssertionError(f"{path} has no initial_data_prefix")


def _output_prefix(path: Path) -> str:
    for line in path.read_text().splitlines():
        key, _, value = line.split("#")[0].partition("=")
        if key.strip() == "output_h5data_prefix":
            return value.strip().strip("'\"")
    return "output_data"


def _runnable(name):
    return name in QUICK


@pytest.mark.parametrize(
    "name, dim, generator, after",
    [pytest.param(*s, marks=() if _runnable(s[0]) else pytest.mark.slow, id=s[0]) for s in SAMPLES])
def test_sample_runs_a_few_steps(tmp_path, run_cli, name, dim, generator, after):
    extra = []
    if after is not None:
        # the evolution file continues the data its generator file wrote
        first = _copy(tmp_path, after)
        prev = SAMPLES[[s[0] for s in SAMPLES].index(after)]
        if prev[3] is None:
            res = run_cli("generate", first.name, *_sets(prev[1], prev[2]), cwd=tmp_path)
            data = f"{_initial_data_prefix(first)}.h5part"
        else:  # a chain of two: relaxation after initial
            test_sample_runs_a_few_steps(tmp_path, run_cli, *prev)
            res = None
            data = f"{_output_prefix(first)}.h5part"
        assert res is None or res.returncode == 0, res.stderr
        assert (tmp_path / data).is_file()
        extra = ["--set", f"initial_data={data}"]
    path, res = _run(run_cli, tmp_path, name, dim, generator if after is None else None, extra)
    assert res.returncode == 0, res.stderr
    out = tmp_path / f"{_output_prefix(path)}.h5part"
    assert out.exists()
    p, info = read_snapshot(out)
    assert info.dimension == dim and info.iteration >= 2
    assert np.isfinite(p.x).all() and np.isfinite(p.rho).all() and (p.rho > 0).all()


CASES = [
    ("sodtube.par", 1, "sodtube", "sodtube_evolution", 20),
    ("kh.par", 2, "kelvin_helmholtz", "ev_KH_t1_n30", 10),
    pytest.param("sedov.par", 2, "sedov", "sedov_evolution", 10, marks=pytest.mark.slow),
    pytest.param("noh.par", 2, "noh", "noh_evolution", 10, marks=pytest.mark.slow),
    pytest.param("rt.par", 2, "rayleigh_taylor", "ev_RT_n30", 10, marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name, dim, generator, prefix, iterations", CASES)
def test_flecsph_file_runs_unchanged(tmp_path, run_cli, name, dim, generator, prefix, iterations):
    res = run_cli("run", str(DATA / name), "--set", f"dimension={dim}", "--set",
                  f"generator={generator}", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / f"{prefix}.h5part"
    assert out.exists()
    steps = list_steps(out)
    assert len(steps) >= 2
    p, info = read_snapshot(out)
    assert info.iteration == iterations and info.dimension == dim
    assert np.isfinite(p.rho).all() and (p.u > 0).all()


# ---------------------------------------------------------------------------
# a FleCSPH output file as initial data (its mpisph/test/io_test.h5part)


def test_flecsph_io_test_file_reads_with_its_attributes():
    """1000 particles on a 10^3 lattice of spacing 0.05, h = 0.05, rho = P = 0 (FleCSPH
    wrote it before any density pass); file attributes dimension = 3, nparticles, timestep."""
    p, info = read_snapshot(DATA / "io_test.h5part")
    assert len(p.m) == 1000 and info.dimension == 3
    assert (p.rho == 0).all() and (p.h == 0.05).all()


def test_flecsph_io_test_file_as_initial_data_is_refused_in_one_line(tmp_path, run_cli, write):
    """No traceback, no ZeroDivisionError: its h (the lattice spacing, no neighbour inside
    the kernel's support) cannot start a run; the refusal names the particle."""
    shutil.copy(DATA / "io_test.h5part", tmp_path)
    write("dimension = 3\ninitial_data = io_test.h5part\ntime.final_iteration = 2\noutput.prefix = out\n",
          "run.par")
    res = run_cli("run", "run.par", cwd=tmp_path)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr and "ZeroDivision" not in res.stderr
    line = [x for x in res.stderr.splitlines() if x.startswith("flecsph: run failed")]
    assert len(line) == 1 and "particle id 0" in line[0] and "h diverging" in line[0]
    # its dimension attribute is honoured: a 2D run is refused before anything runs
    write("dimension = 2\ninitial_data = io_test.h5part\noutput.prefix = out2\n", "run2.par")
    res = run_cli("run", "run2.par", cwd=tmp_path)
    assert res.returncode == 2 and "flecsph: error: initial_data io_test.h5part: dimension 3, but the run " \
                                   "has dimension = 2" in res.stderr
    assert not (tmp_path / "out2.h5part").exists()
