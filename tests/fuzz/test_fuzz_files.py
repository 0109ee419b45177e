"""Damaged ``initial_data`` / ``--restart`` files: the readers never show a traceback.

A fixture writes a small run's real output with the project's own writers (two
snapshots: step files and the index, and a checkpoint with the hydro driver's
state).  Seeded mutations (``numpy.random.default_rng(SEED)``: the same files on
every run) copy one of them and damage it: truncate it, flip or zero bytes,
delete datasets or attributes, change dtypes and shapes, insert NaN/inf,
duplicate ids, replace datasets by soft-link loops, external links or external
raw storage, declare 2^31 particles or none, corrupt the layout JSON, the
checkpoint's state, its types table, ...  Each damaged file is read as the
driver reads it (:func:`read_snapshot` for ``initial_data``,
:func:`read_restart` for ``--restart``), and the outcome must be one of

- ``ok``: the file reads, and what it gives is usable: N > 0, every float field
  finite, ids unique and non-negative, the time finite, the checkpoint's
  per-particle state arrays of length N and finite;
- ``refused``: a :class:`~flecsph.core.errors.FlecsphError` whose message is one
  line of printable characters (no terminal escapes from names in the file).

Anything else is counted: ``traceback`` (another exception), ``accepted``
(damage read silently: NaN, duplicate ids, zero particles, ...), ``message``
(a refusal on several lines or with control characters), ``crash`` (a signal,
e.g. a segfault in HDF5) and ``hang`` (no answer within :data:`CASE_TIMEOUT`).
The files are read in a worker subprocess (restarted after a crash or a hang)
with its address space limited, so a segfault or a 16 GiB allocation cannot
take the test run down with it.

Run as a script (``python tests/fuzz/test_fuzz_files.py [N]``) it prints the
counts and every case that is not ``ok``/``refused``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

SEED = 20261217
CASE_TIMEOUT = 20.0  # s for one file; the slowest legitimate read here takes ~0.05 s
N_PARTICLES = 24
DIM = 2
WORKER_MEMORY = 3 << 30  # RLIMIT_AS of the worker: a 2^31-particle allocation fails fast

GOOD = ("ok", "refused")


# ----------------------------------------------------------------------------
# the real output the mutations start from


def write_sources(directory: Path) -> dict[str, Path]:
    """A 2D run's output: step files, index, checkpoint; plus a foreign HDF5
    file (``secret.h5``) and a raw file for the external-link/storage cases."""
    from flecsph.core.io.checkpoint import write_checkpoint
    from flecsph.core.io.h5part import SnapshotWriter
    from flecsph.core.particles import Particles

    rng = np.random.default_rng(1)
    directory.mkdir(parents=True, exist_ok=True)
    p = Particles(N_PARTICLES, DIM)
    p.x[:] = rng.random((N_PARTICLES, DIM))
    p.v[:] = rng.standard_normal((N_PARTICLES, DIM))
    p.m[:] = 1.0 / N_PARTICLES
    p.rho[:] = 1.0 + rng.random(N_PARTICLES)
    p.u[:] = 2.5
    p.h[:] = 0.1
    p.P[:] = 0.4 * p.rho * p.u
    p.c[:] = 1.0
    p.id[:] = rng.permutation(N_PARTICLES) + 100
    p.require("alpha")[:] = 1.0
    attrs = {"kernel": "wendland_c4", "config": "dimension = 2\n", "box_lo": np.zeros(DIM),
             "box_hi": np.ones(DIM)}
    writer = SnapshotWriter(directory / "run", DIM, attrs)
    writer.write(p, step=0, time=0.0, dt=1e-3)
    writer.write(p, step=10, time=0.01, dt=1e-3)
    n = N_PARTICLES
    state = {"time": 0.01, "step": 10, "dt": 1e-3, "energy": "internal", "formulation": "standard",
             "eos": "ideal", "dudt": rng.standard_normal(n), "omega": np.ones(n),
             "vsig": np.ones(n), "v_eval": rng.standard_normal((n, DIM)), "divv": np.zeros(n),
             "box_lo": np.zeros(DIM), "box_hi": np.ones(DIM)}
    write_checkpoint(directory / "run.checkpoint.h5", p, state)
    with h5py.File(directory / "secret.h5", "w") as f:
        f["x"] = np.arange(n, dtype=float)
        f["payload"] = np.frombuffer(b"SECRET!!" * n, dtype=np.float64)
    (directory / "secret.raw").write_bytes(b"SECRET!!" * 4 * n)
    return {"step": directory / "run_00001.h5part", "index": directory / "run.h5part",
            "checkpoint": directory / "run.checkpoint.h5", "dir": directory}


# ----------------------------------------------------------------------------
# mutations: f(src, dst, rng, sources) writes the damaged file dst from src


def _copy(src, dst):
    shutil.copyfile(src, dst)


def _group(f):
    """The step group of a step file, or the checkpoint's particles group."""
    return f["particles"] if "particles" in f else f[[k for k in f if k.startswith("Step#")][0]]


def _float_datasets(g):
    return [k for k in g if isinstance(g.get(k, getlink=True), h5py.HardLink)
            and isinstance(g[k], h5py.Dataset) and g[k].dtype.kind == "f"]


def _replace(g, name, data=None, **kw):
    del g[name]
    if data is None:
        g.create_dataset(name, **kw)
    else:
        g.create_dataset(name, data=data, **kw)


def m_truncate(src, dst, rng, s):
    raw = Path(src).read_bytes()
    Path(dst).write_bytes(raw[: int(len(raw) * rng.uniform(0.02, 0.98))])


def m_flip(src, dst, rng, s):
    raw = bytearray(Path(src).read_bytes())
    for _ in range(int(rng.integers(1, 24))):
        raw[int(rng.integers(0, len(raw)))] ^= 1 << int(rng.integers(0, 8))
    Path(dst).write_bytes(bytes(raw))


def m_zero_block(src, dst, rng, s):
    raw = bytearray(Path(src).read_bytes())
    start = int(rng.integers(0, len(raw)))
    size = int(rng.integers(8, 512))
    raw[start:start + size] = bytes(len(raw[start:start + size]))
    Path(dst).write_bytes(bytes(raw))


def m_empty(src, dst, rng, s):
    Path(dst).write_bytes(b"")


def m_text(src, dst, rng, s):
    Path(dst).write_text("x y z\n1 2 3\n")


def m_fifo(src, dst, rng, s):
    os.mkfifo(dst)


def m_directory(src, dst, rng, s):
    os.mkdir(dst)


def _h5(edit):
    """A mutation that copies the file and edits it with h5py."""
    def mutation(src, dst, rng, s):
        _copy(src, dst)
        with h5py.File(dst, "r+") as f:
            edit(f, rng, s)
    mutation.__name__ = edit.__name__
    return mutation


BASIC = ["x", "y", "vx", "u", "rho", "m", "id", "h", "P", "cs", "alpha"]


@_h5
def del_dataset(f, rng, s):
    g = _group(f)
    names = [k for k in (BASIC if "particles" not in f else list(g)) if k in g]
    del g[names[int(rng.integers(len(names)))]]


@_h5
def del_step_attr(f, rng, s):
    g = _group(f)
    keys = [k for k in g.attrs]
    del g.attrs[keys[int(rng.integers(len(keys)))]]


@_h5
def del_time(f, rng, s):
    g = f["state"] if "state" in f else _group(f)
    for k in ("time", "TimeValue"):
        if k in g.attrs:
            del g.attrs[k]


@_h5
def del_file_attr(f, rng, s):
    keys = [k for k in f.attrs]
    del f.attrs[keys[int(rng.integers(len(keys)))]]


BAD_DTYPES = ["bytes", "vlen-str", "compound", "float32", "int8", "bool", "complex", "object-ref"]


@_h5
def change_dtype(f, rng, s):
    g = _group(f)
    names = [k for k in g if isinstance(g[k], h5py.Dataset)]
    name = names[int(rng.integers(len(names)))]
    old = g[name][()]
    kind = BAD_DTYPES[int(rng.integers(len(BAD_DTYPES)))]
    n = old.shape[0]
    if kind == "bytes":
        _replace(g, name, np.array([b"%d" % i for i in range(n)], dtype="S8"))
    elif kind == "vlen-str":
        _replace(g, name, np.array([str(i) for i in range(n)], dtype=object), dtype=h5py.string_dtype())
    elif kind == "compound":
        data = np.zeros(n, dtype=[("a", "f8"), ("b", "i4")])
        _replace(g, name, data)
    elif kind == "complex":
        _replace(g, name, old.astype(complex) if old.ndim else np.complex128(1))
    elif kind == "object-ref":
        _replace(g, name, shape=(n,), dtype=h5py.ref_dtype)
    else:
        _replace(g, name, old.astype(kind))


@_h5
def change_shape(f, rng, s):
    g = _group(f)
    names = [k for k in g if isinstance(g[k], h5py.Dataset)]
    name = names[int(rng.integers(len(names)))]
    old = g[name][()]
    how = ["short", "long", "2d", "scalar", "empty"][int(rng.integers(5))]
    if how == "short":
        _replace(g, name, old[:-1])
    elif how == "long":
        _replace(g, name, np.concatenate([old, old[:1]]))
    elif how == "2d":
        _replace(g, name, np.stack([old, old], axis=-1))
    elif how == "scalar":
        _replace(g, name, old.reshape(-1)[0])
    else:
        _replace(g, name, old[:0])


@_h5
def insert_nonfinite(f, rng, s):
    g = _group(f)
    names = _float_datasets(g)
    name = names[int(rng.integers(len(names)))]
    data = g[name][()]
    flat = data.reshape(-1)
    flat[int(rng.integers(flat.size))] = [np.nan, np.inf, -np.inf][int(rng.integers(3))]
    g[name][...] = data


@_h5
def bad_ids(f, rng, s):
    g = _group(f)
    ids = g["id"][()]
    how = ["duplicate", "negative", "float", "huge-unsigned"][int(rng.integers(4))]
    if how == "duplicate":
        ids[1] = ids[0]
        g["id"][...] = ids
    elif how == "negative":
        ids[int(rng.integers(ids.size))] = -5
        g["id"][...] = ids
    elif how == "float":
        _replace(g, "id", ids.astype(float) + 0.5)
    else:
        _replace(g, "id", ids.astype(np.uint64) + np.uint64(2**63))


@_h5
def soft_link_loop(f, rng, s):
    g = _group(f)
    name = ["u", "x", "m", "id"][int(rng.integers(4))]
    del g[name]
    path = g.name + "/" + name
    if rng.random() < 0.5:
        g[name] = h5py.SoftLink(path)  # to itself
    else:
        g[name] = h5py.SoftLink(g.name + "/loop_b")
        g["loop_b"] = h5py.SoftLink(path)


@_h5
def dangling_soft_link(f, rng, s):
    g = _group(f)
    del g["u"]
    g["u"] = h5py.SoftLink("/nowhere/at/all")


@_h5
def soft_link_to_group(f, rng, s):
    g = _group(f)
    del g["rho"]
    g["rho"] = h5py.SoftLink("/")


@_h5
def external_link(f, rng, s):
    g = _group(f)
    name = ["x", "u", "alpha"][int(rng.integers(3))]
    del g[name]
    target = str(s["dir"] / "secret.h5") if rng.random() < 0.5 else "secret.h5"
    g[name] = h5py.ExternalLink(target, "/payload")


@_h5
def external_storage(f, rng, s):
    g = _group(f)
    name = ["x", "u", "alpha", "m"][int(rng.integers(4))]
    if name not in g:
        name = "x"
    n = g[name].shape[0]
    del g[name]
    raw = str(s["dir"] / "secret.raw") if rng.random() < 0.5 else "secret.raw"
    g.create_dataset(name, shape=(n,), dtype="f8", external=[(raw, 0, 8 * n)])


@_h5
def declare_2_31(f, rng, s):
    g = _group(f)
    big = 2**31 + int(rng.integers(0, 3))
    if "particles" in f and rng.random() < 0.5:
        g.attrs["n"] = np.int64(big)
        return
    for name in [k for k in g if isinstance(g[k], h5py.Dataset)]:
        shape = (big,) + g[name].shape[1:]
        dtype = g[name].dtype
        _replace(g, name, shape=shape, dtype=dtype, chunks=True)  # no data written: the file stays small


@_h5
def zero_particles(f, rng, s):
    g = _group(f)
    for name in [k for k in g if isinstance(g[k], h5py.Dataset)]:
        old = g[name][()]
        _replace(g, name, old[:0])
    if "particles" in f:
        g.attrs["n"] = np.int64(0)


@_h5
def bad_count_attr(f, rng, s):
    if "particles" in f:
        f["particles"].attrs["n"] = [np.int64(-1), np.int64(N_PARTICLES + 1), "many", 1.5][int(rng.integers(4))]
    else:
        _group(f).attrs["nparticles"] = np.int64(N_PARTICLES + int(rng.integers(1, 5)))


def _time_holder(f):
    return f["state"] if "state" in f else _group(f)


_time_holder_doc = "state of a checkpoint, the step group of a snapshot"


@_h5
def bad_time(f, rng, s):
    h = _time_holder(f)
    value = [np.nan, np.inf, -np.inf, "soon", np.array([0.0, 1.0, 2.0])][int(rng.integers(5))]
    h.attrs["time"] = value
    if "TimeValue" in h.attrs:
        h.attrs["TimeValue"] = value


@_h5
def bad_dimension(f, rng, s):
    f.attrs["dimension"] = [np.int32(7), np.int32(0), np.int32(-1), "two", np.float64(2.5)][int(rng.integers(5))]


@_h5
def bad_layout(f, rng, s):
    g = _group(f)
    choices = ["{not json", "[1, 2]", json.dumps({"x": 5}), json.dumps({"x": ["x", "y", "z", "w"]}),
               json.dumps({"x": ["x", "y"], "u": "nowhere"}), json.dumps({"x": ["x", "y"], "\x1b[2Jevil": "u"}),
               json.dumps({"x": ["x", "y"], "u": ["u", "u"]}), json.dumps({"x": ["x", "y"], "v": "vx"}),
               json.dumps({"x": ["x", "y"], "n": "u"}), json.dumps({"x": ["x", "y"], "rho": ["rho", "rho"]})]
    g.attrs["flecsph_layout"] = choices[int(rng.integers(len(choices)))]


@_h5
def escape_names(f, rng, s):
    g = _group(f)
    evil = ["\x1b[31mred\x1b[0m", "bell\x07", "two\nlines", "\x1b]0;title\x07", "rtl\u202eevil"][int(rng.integers(5))]
    how = int(rng.integers(3))
    if how == 0:  # a dataset of that name the layout asks for, absent
        layout = json.loads(g.attrs["flecsph_layout"]) if "flecsph_layout" in g.attrs else {"x": ["x", "y"]}
        layout["alpha"] = evil
        g.attrs["flecsph_layout"] = json.dumps(layout)
    elif how == 1:  # a bad dataset of that name in a FleCSPH-layout file
        if "flecsph_layout" in g.attrs:
            del g.attrs["flecsph_layout"]
        g[evil] = np.array([b"x"] * N_PARTICLES)
    else:  # an attribute string
        f.attrs["dimension"] = evil


@_h5
def bad_box(f, rng, s):
    value = ["[0, 1]", np.array([0.0]), np.array([np.nan, 1.0]), np.array([1.0, 1.0, 1.0])][int(rng.integers(4))]
    if "state" in f:  # the checkpoint keeps the box as state arrays
        del f["state"]["box_lo"]
        if isinstance(value, str):
            types = json.loads(f["state"].attrs["__types__"])
            types["box_lo"] = "str"
            f["state"].attrs["__types__"] = json.dumps(types)
            f["state"].attrs["box_lo"] = value
        else:
            f["state"]["box_lo"] = value
    else:
        f.attrs["box_lo"] = value


@_h5
def step_not_group(f, rng, s):
    name = [k for k in f if k.startswith("Step#")][-1]
    del f[name]
    f[name] = np.zeros(3)


# index files: the links to the step files


def _index_edit(edit):
    def mutation(src, dst, rng, s):
        d = Path(dst).parent
        for p in s["dir"].glob("run_*.h5part"):  # the step files beside the damaged index
            target = d / p.name.replace("run_", Path(dst).stem + "_")
            if not target.exists():
                _copy(p, target)
        _copy(src, dst)
        with h5py.File(dst, "r+") as f:
            for k in list(f):  # links renamed to the copies
                link = f.get(k, getlink=True)
                if isinstance(link, h5py.ExternalLink):
                    del f[k]
                    f[k] = h5py.ExternalLink(link.filename.replace("run_", Path(dst).stem + "_"), link.path)
            edit(f, rng, s, Path(dst))
    mutation.__name__ = edit.__name__
    return mutation


@_index_edit
def index_intact(f, rng, s, dst):
    pass


@_index_edit
def index_missing_target(f, rng, s, dst):
    del f["Step#1"]
    f["Step#1"] = h5py.ExternalLink(dst.stem + "_00077.h5part", "/Step#0")


@_index_edit
def index_foreign_target(f, rng, s, dst):
    del f["Step#1"]
    target = [str(s["dir"] / "secret.h5"), "secret.h5", "../" + s["dir"].name + "/run_00000.h5part",
              str(s["step"]), "run_00000.h5part"][int(rng.integers(5))]
    f["Step#1"] = h5py.ExternalLink(target, "/")


@_index_edit
def index_soft_loop(f, rng, s, dst):
    del f["Step#1"]
    f["Step#1"] = h5py.SoftLink("/Step#1")


@_index_edit
def index_target_path(f, rng, s, dst):
    del f["Step#1"]
    f["Step#1"] = h5py.ExternalLink(dst.stem + "_00001.h5part", ["/nowhere", "/Step#0/x", "/"][int(rng.integers(3))])


# checkpoint state


@_h5
def state_del(f, rng, s):
    st = f["state"]
    keys = [k for k in st.attrs if k != "__types__"] + list(st)
    key = keys[int(rng.integers(len(keys)))]
    if key in st.attrs:
        del st.attrs[key]
    else:
        del st[key]


@_h5
def state_short_array(f, rng, s):
    st = f["state"]
    names = [k for k in st if st[k].ndim >= 1 and st[k].shape[0] == N_PARTICLES]
    name = names[int(rng.integers(len(names)))]
    old = st[name][()]
    how = int(rng.integers(4))
    del st[name]
    st[name] = [old[:-1], old.astype("S8") if old.ndim == 1 else old[:, :1], np.full_like(old, np.nan), old[:0]][how]


@_h5
def state_bad_scalar(f, rng, s):
    st = f["state"]
    key = ["time", "dt", "step"][int(rng.integers(3))]
    st.attrs[key] = [np.nan, np.inf, "abc", np.array([1.0, 2.0])][int(rng.integers(4))]


@_h5
def state_bad_types(f, rng, s):
    st = f["state"]
    st.attrs["__types__"] = ["{broken", json.dumps({"time": "pickle"}), json.dumps([1, 2]),
                             json.dumps({"time": "float", "ghost": "ndarray"}), json.dumps({"\x1b[2J": "int"})][int(rng.integers(5))]


@_h5
def checkpoint_header(f, rng, s):
    how = int(rng.integers(5))
    if how == 0:
        f.attrs["format_version"] = np.int64(99)
    elif how == 1:
        f.attrs["format_version"] = "one"
    elif how == 2:
        del f["state"]
    elif how == 3:
        del f["particles"]
    else:
        f.attrs["dimension"] = np.int32(5)


def m_intact(src, dst, rng, s):
    _copy(src, dst)


#: (mutation, sources it applies to)
MUTATIONS = [
    (m_intact, ("step", "checkpoint")),
    (m_truncate, ("step", "index", "checkpoint")),
    (m_flip, ("step", "checkpoint")),
    (m_zero_block, ("step", "checkpoint")),
    (m_empty, ("step",)),
    (m_text, ("step",)),
    (m_fifo, ("step",)),
    (m_directory, ("step",)),
    (del_dataset, ("step", "checkpoint")),
    (del_step_attr, ("step",)),
    (del_time, ("step", "checkpoint")),
    (del_file_attr, ("step", "checkpoint")),
    (change_dtype, ("step", "checkpoint")),
    (change_shape, ("step", "checkpoint")),
    (insert_nonfinite, ("step", "checkpoint")),
    (bad_ids, ("step", "checkpoint")),
    (soft_link_loop, ("step", "checkpoint")),
    (dangling_soft_link, ("step",)),
    (soft_link_to_group, ("step",)),
    (external_link, ("step", "checkpoint")),
    (external_storage, ("step", "checkpoint")),
    (declare_2_31, ("step", "checkpoint")),
    (zero_particles, ("step", "checkpoint")),
    (bad_count_attr, ("step", "checkpoint")),
    (bad_time, ("step", "checkpoint")),
    (bad_dimension, ("step", "checkpoint")),
    (bad_layout, ("step",)),
    (escape_names, ("step",)),
    (bad_box, ("step", "checkpoint")),
    (step_not_group, ("step",)),
    (index_intact, ("index",)),
    (index_missing_target, ("index",)),
    (index_foreign_target, ("index",)),
    (index_soft_loop, ("index",)),
    (index_target_path, ("index",)),
    (state_del, ("checkpoint",)),
    (state_short_array, ("checkpoint",)),
    (state_bad_scalar, ("checkpoint",)),
    (state_bad_types, ("checkpoint",)),
    (checkpoint_header, ("checkpoint",)),
]


def make_cases(directory: Path, count: int, seed: int = SEED) -> list[dict]:
    """``count`` damaged files in ``directory``: the mutations in turn, parameters from the seed.

    Snapshot mutations are read half as ``initial_data`` (read_snapshot), half as
    ``--restart`` (read_restart); checkpoint mutations as ``--restart``."""
    sources = write_sources(directory / "src")
    rng = np.random.default_rng(seed)
    pairs = [(m, src) for m, srcs in MUTATIONS for src in srcs]
    cases = []
    for i in range(count):
        mutation, src = pairs[i % len(pairs)]
        case_dir = directory / f"c{i:04d}"
        case_dir.mkdir()
        dst = case_dir / ("run.checkpoint.h5" if src == "checkpoint" else f"case{i}.h5part")
        mutation(sources[src], dst, rng, sources)
        reader = "restart" if src == "checkpoint" or rng.random() < 0.5 else "snapshot"
        cases.append({"i": i, "mutation": mutation.__name__, "source": src, "reader": reader,
                      "path": str(dst)})
    return cases


# ----------------------------------------------------------------------------
# the worker: reads each case and classifies the outcome

WORKER = textwrap.dedent(r'''
    import json, resource, sys, traceback
    import numpy as np
    limit = int(sys.argv[3])
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    from flecsph.core.errors import FlecsphError
    from flecsph.core.io.h5part import read_snapshot
    from flecsph.core.io.checkpoint import read_restart

    PER_PARTICLE_STATE = ("dudt", "omega", "vsig", "v_eval", "divv")

    def damage(p, time, state):
        """What is wrong with data that was read, or None."""
        if p.n <= 0:
            return f"{p.n} particles"
        for name, arr in p.fields.items():
            if arr.shape[0] != p.n:
                return f"field {name} has {arr.shape[0]} rows for {p.n} particles"
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                return f"field {name} is not finite"
        ids = p.id
        if ids.dtype.kind not in "iu" or (ids < 0).any() or np.unique(ids).size != ids.size:
            return "ids not unique non-negative integers"
        if time is None or not np.isfinite(float(time)):
            return f"time {time!r}"
        for key in PER_PARTICLE_STATE:
            if state is not None and key in state:
                arr = np.asarray(state[key])
                if arr.ndim < 1 or arr.shape[0] != p.n or arr.dtype.kind != "f" or not np.isfinite(arr).all():
                    return f"state {key} shape {arr.shape} dtype {arr.dtype}"
        return None

    cases = json.load(open(sys.argv[1]))
    out = open(sys.argv[2], "a")
    for case in cases:
        out.write(json.dumps({"i": case["i"], "start": True}) + "\n"); out.flush()
        try:
            if case["reader"] == "snapshot":
                p, info = read_snapshot(case["path"])
                problem = damage(p, info.time, None)
            else:
                p, state = read_restart(case["path"])
                problem = damage(p, state.get("time"), state)
            outcome, detail = ("ok", "") if problem is None else ("accepted", problem)
        except FlecsphError as exc:
            msg = str(exc)
            outcome = "refused" if msg and msg.isprintable() else "message"
            detail = msg
        except BaseException as exc:
            outcome = "traceback"
            detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        out.write(json.dumps({"i": case["i"], "outcome": outcome, "detail": detail[:400]}) + "\n")
        out.flush()
''')


def run_cases(cases: list[dict], workdir: Path, timeout: float = CASE_TIMEOUT) -> dict[int, dict]:
    """Read every case in a worker subprocess; a crash or hang is charged to its case
    and the worker restarts with the next one."""
    env = dict(os.environ)
    results: dict[int, dict] = {}
    todo = list(cases)
    while todo:
        case_file = workdir / "cases.json"
        result_file = workdir / "results.jsonl"
        case_file.write_text(json.dumps(todo))
        result_file.write_text("")
        proc = subprocess.Popen([sys.executable, "-c", WORKER, str(case_file), str(result_file),
                                 str(WORKER_MEMORY)], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
        last_progress, seen = time.monotonic(), 0
        status = None
        while True:
            lines = result_file.read_text().splitlines()
            if len(lines) != seen:
                seen, last_progress = len(lines), time.monotonic()
            rc = proc.poll()
            if rc is not None:
                status = "exit" if rc == 0 else f"crash (signal {-rc})" if rc < 0 else f"crash (exit {rc})"
                break
            if time.monotonic() - last_progress > timeout:
                proc.kill()
                proc.wait()
                status = "hang"
                break
            time.sleep(0.01)
        stderr = proc.stderr.read().decode(errors="replace")
        proc.stderr.close()
        started = None
        for line in result_file.read_text().splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if rec.get("start"):
                started = rec["i"]
            else:
                results[rec["i"]] = rec
                started = None
        if started is not None:  # the case the worker died or hung in
            outcome = "hang" if status == "hang" else "crash"
            results[started] = {"i": started, "outcome": outcome, "detail": f"{status}: {stderr[-300:]}"}
        elif status != "exit":
            raise RuntimeError(f"fuzz worker failed outside a case ({status}): {stderr[-2000:]}")
        todo = [c for c in todo if c["i"] not in results]
    return results


def summarise(cases, results) -> dict[str, int]:
    counts: dict[str, int] = {}
    for case in cases:
        outcome = results[case["i"]]["outcome"]
        counts[outcome] = counts.get(outcome, 0) + 1
    return counts


def _bad(cases, results):
    return [(c, results[c["i"]]) for c in cases if results[c["i"]]["outcome"] not in GOOD]


def _check(tmp_path, count, seed):
    cases = make_cases(tmp_path, count, seed)
    results = run_cases(cases, tmp_path)
    bad = _bad(cases, results)
    report = "\n".join(f"{c['i']} {c['mutation']}/{c['source']}/{c['reader']}: {r['outcome']}: {r['detail']}"
                       for c, r in bad)
    assert not bad, f"{len(bad)} of {len(cases)} damaged files not refused cleanly:\n{report}"
    return cases, results


def test_damaged_files_are_read_or_refused_on_one_line(tmp_path):
    cases, results = _check(tmp_path, 100, SEED)
    by_mutation = {}
    for c in cases:
        by_mutation.setdefault(c["mutation"], set()).add(results[c["i"]]["outcome"])
    # the controls read; the clearly damaged are refused, never read
    assert by_mutation["m_intact"] == {"ok"} and by_mutation["index_intact"] == {"ok"}
    for name in ("m_empty", "m_text", "m_fifo", "m_directory", "zero_particles", "declare_2_31",
                 "external_link", "external_storage", "soft_link_loop", "index_foreign_target",
                 "index_missing_target", "index_soft_loop", "state_short_array"):
        assert by_mutation[name] == {"refused"}, name


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_more_damaged_files(tmp_path, seed):
    _check(tmp_path, 300, seed)


if __name__ == "__main__":
    import tempfile

    count = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else SEED
    with tempfile.TemporaryDirectory() as d:
        cases = make_cases(Path(d), count, seed)
        t0 = time.monotonic()
        results = run_cases(cases, Path(d))
        print(f"{len(cases)} damaged files, {time.monotonic() - t0:.1f} s: {summarise(cases, results)}")
        for c, r in _bad(cases, results):
            print(f"  {c['i']:3d} {c['mutation']}/{c['source']}/{c['reader']}: {r['outcome']}: {r['detail'][:200]}")
