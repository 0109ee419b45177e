"""The compile cache (core/jit.py): where it lives, one compiler at a time, damaged entries.

The race it guards against (numba issues 4807, 10128) corrupted the cache here
and every later run segfaulted; these tests check the mechanism directly: two
processes that start compiling the same function at the same instant compile
it once, in one of them, and the other loads the result.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

# a parallel function: compiling it takes ~1 s, long enough for two processes to overlap
_MODULE = '''
import numpy as np
import numba
from numba import prange
from flecsph.core import jit as _jit  # noqa: F401

@numba.njit(cache=True, parallel=True)
def work(x):
    out = np.empty_like(x)
    for i in prange(x.shape[0]):
        s = 0.0
        for k in range(5):
            s += np.sin(x[i] * k) ** 2 + np.cos(x[i] + k)
        out[i] = s
    return out
'''

_CHILD = '''
import json, os, sys, time
import numpy as np

start = float(sys.argv[1])
sys.path.insert(0, os.environ["FLECSPH_CACHE_DIR"])
import flecsph.core.jit  # noqa: F401
import lockprobe
while time.time() < start:
    time.sleep(0.001)
y = lockprobe.work(np.linspace(0.0, 1.0, 1000))
stats = lockprobe.work.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "sum": float(y.sum())}))
'''


def _env(cache):
    env = dict(os.environ)
    env["FLECSPH_CACHE_DIR"] = str(cache)
    env.pop("NUMBA_CACHE_DIR", None)
    return env


def _probe(tmp_path, n=2):
    cache = tmp_path / "cache"
    cache.mkdir(exist_ok=True)
    (cache / "lockprobe.py").write_text(_MODULE)
    child = tmp_path / "child.py"
    child.write_text(_CHILD)
    start = time.time() + 3.0  # every process is imported and waiting by then
    procs = [subprocess.Popen([sys.executable, str(child), repr(start)], env=_env(cache),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(n)]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=240)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    return cache, results


def test_concurrent_compiles_are_serialised_and_the_second_process_loads(tmp_path):
    cache, results = _probe(tmp_path)
    # exactly one process compiled (a cache miss), the other found its entry
    assert sorted(r["misses"] for r in results) == [0, 1], results
    assert sorted(r["hits"] for r in results) == [0, 1], results
    # (without the lock both compile at once: this test fails, checked by hand)
    assert results[0]["sum"] == results[1]["sum"]
    # the entry is in the flecsph cache folder, not beside the source
    assert list((cache / "numba").rglob("lockprobe.work-*.nbi"))
    assert not (cache / "__pycache__").exists() or not list((cache / "__pycache__").glob("*.nbi"))


def test_a_damaged_entry_is_discarded_and_compiled_again(tmp_path):
    cache, results = _probe(tmp_path, n=1)
    good = results[0]["sum"]
    data = list((cache / "numba").rglob("lockprobe.work-*.nbc"))
    assert data
    for f in data:
        f.write_bytes(b"\x80\x04garbage, not a pickle")
    _, again = _probe(tmp_path, n=1)
    assert again[0]["misses"] == 1 and again[0]["sum"] == good


def test_every_cached_flecsph_function_uses_the_flecsph_cache_folder():
    import importlib

    from numba.core.dispatcher import Dispatcher

    from flecsph.core import jit

    names = ["flecsph.core.keys", "flecsph.core.tree", "flecsph.core.traversal",
             "flecsph.core.gravity", "flecsph.core.gravity_gradh", "flecsph.drivers.hydro_gravity"]
    checked = 0
    for name in names:
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if isinstance(obj, Dispatcher) and obj._cache.__class__.__name__ != "NullCache":
                locator = obj._cache._impl.locator
                assert isinstance(locator, jit.FlecsphCacheLocator), (name, obj)
                assert Path(obj._cache.cache_path).is_relative_to(jit.numba_cache_root())
                checked += 1
    assert checked >= 20


def test_a_foreign_file_under_a_generated_name_is_not_imported(tmp_path, monkeypatch):
    from flecsph.core import compose

    monkeypatch.setenv("FLECSPH_CACHE_DIR", str(tmp_path))
    template = "VALUE = 42\n"
    module = compose.generate_module(template, [], "probe")
    path = Path(module.__file__)
    assert module.VALUE == 42
    # a stranger's code under that name: rewritten before import
    compose._loaded.clear()
    compose._by_selection.clear()
    path.write_text("VALUE = 'planted'\n")
    again = compose.generate_module(template, [], "probe")
    assert again.VALUE == 42
    assert "planted" not in path.read_text()


def test_cache_info_and_clear(tmp_path, monkeypatch):
    from flecsph.core import jit

    monkeypatch.setenv("FLECSPH_CACHE_DIR", str(tmp_path))
    build = tmp_path / "numba" / jit.build_tag() / "x"
    build.mkdir(parents=True)
    (build / "f.nbi").write_bytes(b"1234")
    old = tmp_path / "numba" / "numba0.0-old" / "y"
    old.mkdir(parents=True)
    (old / "g.nbc").write_bytes(b"12")
    info = jit.cache_info()
    assert {b["build"]: (b["files"], b["bytes"], b["current"]) for b in info["builds"]} == {
        jit.build_tag(): (1, 4, True), "numba0.0-old": (1, 2, False)}
    assert jit.clear_cache(all_builds=False) == 1
    assert (build / "f.nbi").exists() and not old.exists()
    assert jit.clear_cache() == 1
    assert not (tmp_path / "numba" / jit.build_tag()).exists()


# -- the whole program: four runs at once on an empty cache ----------------------

_SCENES = [
    ("examples/sodtube_1d.par", ["time.final_iteration=20"]),
    ("examples/sodtube_1d.par", ["time.final_iteration=20"]),
    ("examples/sodtube_2d.par", ["time.final_iteration=5"]),
    ("examples/sedov_3d.par", ["time.final_iteration=3", "generator.lattice_nx=12"]),
]


def _run_scene(root, cache, workdir, scene, sets):
    args = [sys.executable, "-c", "import sys; from flecsph.drivers.cli import main; sys.exit(main())",
            "run", str(root / scene)]
    for s in sets:
        args += ["--set", s]
    return subprocess.Popen(args, cwd=workdir, env=_env(cache), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _final_state(workdir, scene):
    import numpy as np

    from flecsph.core.io.h5part import read_snapshot

    prefix = Path(scene).stem
    (path,) = [p for p in Path(workdir).glob("*.h5part") if p.name == f"{prefix}.h5part"] or [None]
    assert path is not None, list(Path(workdir).iterdir())
    particles, info = read_snapshot(path)
    return {k: np.array(v) for k, v in particles.fields.items()}, info.time


@pytest.mark.slow
def test_four_cold_processes_at_once_then_each_alone(tmp_path):
    """Issue 10's acceptance: 4 processes on an empty cache (1D, 1D, 2D, 3D) all exit 0,
    then each alone again (loading only) gives the same state bit for bit."""
    import numpy as np

    root = Path(__file__).resolve().parents[2]
    for scene, _ in _SCENES:
        if not (root / scene).exists():
            pytest.skip(f"{scene} not shipped")
    cache = tmp_path / "cache"
    together = []
    procs = []
    for i, (scene, sets) in enumerate(_SCENES):
        work = tmp_path / f"together{i}"
        work.mkdir()
        procs.append((work, scene, _run_scene(root, cache, work, scene, sets)))
    for work, scene, p in procs:
        out, err = p.communicate(timeout=1200)
        assert p.returncode == 0, f"{scene}: exit {p.returncode}\n{err[-2000:]}"
        together.append(_final_state(work, scene))
    for i, (scene, sets) in enumerate(_SCENES):
        work = tmp_path / f"alone{i}"
        work.mkdir()
        p = _run_scene(root, cache, work, scene, sets)
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, f"{scene} alone: exit {p.returncode}\n{err[-2000:]}"
        fields, t = _final_state(work, scene)
        ref_fields, ref_t = together[i]
        assert t == ref_t
        for name, arr in ref_fields.items():
            np.testing.assert_array_equal(fields[name], arr, err_msg=f"{scene}: {name}")
