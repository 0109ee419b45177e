"""Faults while writing, and two runs on one prefix.

- :class:`OutputLock`: a second process on a live prefix is refused, naming the
  first's pid and host; SIGKILL of the holder frees the prefix.
- Disk full (a 2 MB tmpfs, mounted where root may; otherwise skipped) and
  injected ENOSPC / EROFS / EACCES: one-line :class:`OutputError` naming the
  file and the errno, no temporary file left, every earlier snapshot, the index
  and the previous checkpoint bit-identical, and no segfault (the writer runs
  in a subprocess whose return code is checked).  Before the fix h5py's
  ``File.close()`` segfaulted after ENOSPC (4 of 4 runs on the tmpfs).
"""

import errno
import hashlib
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from flecsph.core.errors import FlecsphError
from flecsph.core.io import (
    OutputBusyError,
    OutputError,
    OutputLock,
    ScalarLog,
    SnapshotWriter,
    list_steps,
    read_checkpoint,
    read_snapshot,
    write_checkpoint,
)
from flecsph.core.io import _files
from flecsph.core.particles import Particles


def particles(n, dim=1, seed=0):
    rng = np.random.default_rng(seed)
    p = Particles(n, dim)
    for arr in p.fields.values():
        if arr.dtype == np.float64:
            arr[...] = rng.random(arr.shape)
    return p


def digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def temps(directory):
    return sorted(p.name for p in Path(directory).iterdir() if _files.TMP_MARK in p.name)


# ----------------------------------------------------------------------------
# the output lock

HOLDER = textwrap.dedent("""
    import sys, time
    from flecsph.core.io import OutputLock
    lock = OutputLock(sys.argv[1]).acquire()
    print("held", flush=True)
    time.sleep(120)
""")

CONTENDER = textwrap.dedent("""
    import sys
    from flecsph.core.io import OutputLock, OutputBusyError
    try:
        OutputLock(sys.argv[1]).acquire()
    except OutputBusyError as exc:
        print(exc)
        sys.exit(3)
    print("acquired")
""")


def test_second_run_on_a_live_prefix_is_refused_and_sigkill_frees_it(tmp_path):
    index = tmp_path / "out" / "sod.h5part"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(index)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        lockfile = tmp_path / "out" / "sod.lock"
        record = json.loads(lockfile.read_text())
        assert record["pid"] == holder.pid and record["host"] == socket.gethostname()
        # another process
        other = subprocess.run([sys.executable, "-c", CONTENDER, str(index)], capture_output=True, text=True,
                               timeout=60)
        assert other.returncode == 3
        expected = (f"output prefix '{tmp_path / 'out' / 'sod'}' is in use by pid {holder.pid} on host "
                    f"{socket.gethostname()} (since {record['since']}): wait for it, or choose another "
                    "output.prefix")
        assert other.stdout.strip() == expected
        # this process, given the prefix rather than the index
        with pytest.raises(OutputBusyError) as busy:
            OutputLock(tmp_path / "out" / "sod").acquire()
        assert str(busy.value) == expected and busy.value.pid == holder.pid
        assert isinstance(busy.value, FlecsphError)
        holder.send_signal(signal.SIGKILL)
        assert holder.wait(timeout=30) == -signal.SIGKILL
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()
        holder.stdout.close()
    # the kernel freed the dead holder's lock: no stale lock to break by hand
    with OutputLock(index) as lock:
        assert lock.held and json.loads(lockfile.read_text())["pid"] == os.getpid()
        with pytest.raises(OutputBusyError, match=f"in use by pid {os.getpid()} "):
            OutputLock(index).acquire()  # a second lock in one process is refused too
    assert not lockfile.exists()  # released: removed
    again = subprocess.run([sys.executable, "-c", CONTENDER, str(index)], capture_output=True, text=True,
                           timeout=60)
    assert again.returncode == 0 and again.stdout.strip() == "acquired"


def test_lock_in_a_read_only_folder_is_an_output_error(tmp_path, monkeypatch):
    real_open = os.open

    def refuse(path, *args, **kwargs):
        if str(path).endswith(".lock"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(OutputError) as err:
        OutputLock(tmp_path / "run.h5part").acquire()
    assert str(err.value) == f"cannot create {tmp_path / 'run.lock'}: [Errno 30] Read-only file system"
    assert err.value.errno == errno.EROFS


# ----------------------------------------------------------------------------
# disk full on a real (tmpfs) file system

FILL = textwrap.dedent("""
    import hashlib, json, sys
    import numpy as np
    from flecsph.core.io import SnapshotWriter, ScalarLog, write_checkpoint, OutputError
    from flecsph.core.io import _files
    from flecsph.core.particles import Particles
    d, direct = sys.argv[1], sys.argv[2] == "direct"
    if direct:
        _files.IMAGE_MAX_BYTES = 0  # HDF5 writes itself, after the free-space check
    rng = np.random.default_rng(0)
    p = Particles(5000, 1)
    for arr in p.fields.values():
        if arr.dtype == np.float64:
            arr[...] = rng.random(arr.shape)
    out = {"written": {}, "errors": []}
    w = SnapshotWriter(d + "/run", 1, {"config": "x"})
    write_checkpoint(d + "/run.checkpoint.h5", p, {"time": 0.0, "dudt": p.u.copy()})
    digest = lambda f: hashlib.sha256(open(f, "rb").read()).hexdigest()
    out["checkpoint"] = digest(d + "/run.checkpoint.h5")
    log = ScalarLog(d + "/run.scalars.dat", ["step", "E"])
    for k in range(100):
        try:
            path = w.write(p, step=k, time=0.5 * k, dt=0.5)
            out["written"][str(path)] = digest(path)
            out["index"] = digest(d + "/run.h5part")
            log.log({"step": k, "E": 1.0})
        except OutputError as exc:
            out["errors"].append([str(exc), exc.errno])
            break
    try:
        write_checkpoint(d + "/run.checkpoint.h5", p, {"time": 1.0, "dudt": p.u.copy()})
    except OutputError as exc:
        out["errors"].append([str(exc), exc.errno])
    try:  # the last free blocks, so the next log row cannot be written
        with open(d + "/filler", "wb") as fill:
            while True:
                fill.write(b"x" * 512)
                fill.flush()
    except OSError:
        pass
    try:
        for _ in range(100):
            log.log({"step": 1, "E": 2.0})
    except OutputError as exc:
        out["errors"].append([str(exc), exc.errno])
    import os
    os.unlink(d + "/filler")
    print(json.dumps(out))
""")


@pytest.fixture
def tmpfs(tmp_path):
    mount = tmp_path / "tmpfs"
    mount.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
                              capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        pytest.skip("cannot run mount")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=30)


@pytest.mark.parametrize("how", ["image", "direct"])
def test_disk_full_is_a_one_line_error_and_keeps_every_earlier_file(tmpfs, how):
    run = subprocess.run([sys.executable, "-c", FILL, str(tmpfs), how], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]  # no segfault (it was -11)
    out = json.loads(run.stdout)
    written = out["written"]
    assert 1 <= len(written) < 100
    (snap_msg, snap_errno), (ckpt_msg, ckpt_errno), (log_msg, log_errno) = out["errors"]
    failed = tmpfs / f"run_{len(written):05d}.h5part"
    assert snap_errno == ckpt_errno == log_errno == errno.ENOSPC
    assert snap_msg.startswith(f"cannot write {failed}: [Errno 28] No space left on device")
    assert ckpt_msg.startswith(f"cannot write {tmpfs / 'run.checkpoint.h5'}: [Errno 28] No space left on device")
    assert log_msg == f"cannot write {tmpfs / 'run.scalars.dat'}: [Errno 28] No space left on device"
    for msg in (snap_msg, ckpt_msg, log_msg):
        assert msg.isprintable()  # one line
    assert temps(tmpfs) == [] and not failed.exists()
    for path, sha in written.items():
        assert digest(path) == sha
    assert digest(tmpfs / "run.h5part") == out["index"]
    assert digest(tmpfs / "run.checkpoint.h5") == out["checkpoint"]
    assert list_steps(tmpfs / "run.h5part") == list(range(len(written)))
    expected = particles(5000, 1, seed=0)
    for k in range(len(written)):
        got, info = read_snapshot(tmpfs / "run.h5part", k)
        assert got.u.tobytes() == expected.u.tobytes() and info.iteration == k
    assert read_checkpoint(tmpfs / "run.checkpoint.h5")[1]["time"] == 0.0


# ----------------------------------------------------------------------------
# injected faults (every machine)


@pytest.mark.parametrize("code,where", [(errno.ENOSPC, "write"), (errno.EROFS, "open"),
                                        (errno.EACCES, "open"), (errno.EDQUOT, "fsync")])
def test_injected_write_faults(tmp_path, monkeypatch, code, where):
    p = particles(50, 2)
    writer = SnapshotWriter(tmp_path / "run", 2, {"config": "x"})
    for k in range(2):
        writer.write(p, step=k, time=float(k), dt=1.0)
    write_checkpoint(tmp_path / "run.checkpoint.h5", p, {"time": 1.0})
    before = {f.name: digest(f) for f in tmp_path.iterdir()}

    def fail(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    target = {"write": "write", "open": "open", "fsync": "fsync"}[where]
    real = getattr(os, target)

    def injected(*args, **kwargs):
        if target == "open" and _files.TMP_MARK not in str(args[0]):
            return real(*args, **kwargs)
        return fail()

    monkeypatch.setattr(_files.os, target, injected)
    with pytest.raises(OutputError) as err:
        writer.write(p, step=2, time=2.0, dt=1.0)
    assert str(err.value) == f"cannot write {tmp_path / 'run_00002.h5part'}: [Errno {code}] {os.strerror(code)}"
    assert err.value.errno == code and isinstance(err.value, FlecsphError)
    with pytest.raises(OutputError) as err:
        write_checkpoint(tmp_path / "run.checkpoint.h5", p, {"time": 2.0})
    assert str(err.value) == f"cannot write {tmp_path / 'run.checkpoint.h5'}: [Errno {code}] {os.strerror(code)}"
    monkeypatch.undo()
    assert temps(tmp_path) == []
    assert {f.name: digest(f) for f in tmp_path.iterdir()} == before
    assert writer.steps == [0, 1] and list_steps(tmp_path / "run.h5part") == [0, 1]
    # the writer goes on once the disk is back
    writer.write(p, step=2, time=2.0, dt=1.0)
    assert list_steps(tmp_path / "run.h5part") == [0, 1, 2]


def test_scalar_log_write_error_names_the_file(tmp_path):
    log = ScalarLog(tmp_path / "s.dat", ["step", "E"])

    class Full:
        closed = False

        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

        def close(self):
            self.closed = True

    log._file.close()
    log._file = Full()
    with pytest.raises(OutputError) as err:
        log.log({"step": 1, "E": 1.0})
    assert str(err.value) == f"cannot write {tmp_path / 's.dat'}: [Errno 28] No space left on device"


def test_free_space_is_checked_before_a_large_direct_write(tmp_path, monkeypatch):
    class Vfs:
        f_bavail, f_frsize, f_blocks = 10, 4096, 1000

    monkeypatch.setattr(_files, "IMAGE_MAX_BYTES", 0)
    monkeypatch.setattr(_files.os, "statvfs", lambda d: Vfs())
    with pytest.raises(OutputError) as err:
        write_checkpoint(tmp_path / "c.h5", particles(1000), {"time": 0.0})
    assert str(err.value).startswith(f"cannot write {tmp_path / 'c.h5'}: [Errno 28] No space left on device "
                                     "(needs about ")
    assert list(tmp_path.iterdir()) == []


def test_stale_checkpoint_temps_are_removed_by_the_next_writer(tmp_path):
    stale = tmp_path / ".run.checkpoint.h5.tmp-4242-deadbeef"
    stale.write_bytes(b"half a checkpoint")
    other = tmp_path / ".other.checkpoint.h5.tmp-4242-deadbeef"
    other.write_bytes(b"not ours")
    write_checkpoint(tmp_path / "run.checkpoint.h5", particles(5), {"time": 0.0})
    assert not stale.exists() and other.exists()
