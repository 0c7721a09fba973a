"""One writer per output file: ``<out>.lock`` holds the writer's host and process id.

A second process that starts on the same output is refused with a clear error (instead of two
processes interleaving checkpoints); a lock left by a process that no longer exists on this host
(killed, machine rebooted) is taken over with a warning. Locks are released when the run ends,
also on errors.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
from pathlib import Path

from ._warnings import warn as _warn

__all__ = ["OutputLockedError", "output_lock", "output_locks"]


class OutputLockedError(RuntimeError):
    """Another live process is writing this output."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _acquire(path: Path) -> Path:
    lock = path.with_name(path.name + ".lock")
    me = {"host": socket.gethostname(), "pid": os.getpid()}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                holder = json.loads(lock.read_text() or "{}")
            except (OSError, ValueError):
                holder = {}
            pid, host = int(holder.get("pid", -1)), holder.get("host")
            if pid == os.getpid() and host == me["host"]:
                raise OutputLockedError(f"{path}: already being written by this process (pid {pid})") from None
            if host == me["host"] and pid > 0 and not _alive(pid):
                _warn(f"{path}: taking over the lock of process {pid}, which no longer runs")
                lock.unlink(missing_ok=True)
                continue
            raise OutputLockedError(
                f"{path} is being written by process {pid} on {host} (lock file {lock}); refusing to start a second "
                f"writer. If that process is gone, delete the lock file."
            ) from None
        except OSError as e:  # read-only file system, no permission, ...
            raise OutputLockedError(f"cannot write the output {str(path)!r}: {e.strerror or e} (its folder "
                                    f"{str(path.parent)!r} must be writable: a run keeps its lock file and "
                                    f"temporary checkpoint beside the output)") from None
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        return lock
    raise OutputLockedError(f"{path}: could not take the lock {lock}")


@contextlib.contextmanager
def output_locks(paths):
    """Hold the locks of every path (all or none) for the duration of the block."""
    taken = []
    try:
        for p in paths:
            taken.append(_acquire(Path(p)))
        yield
    finally:
        for lock in taken:
            with contextlib.suppress(OSError):
                lock.unlink()


def output_lock(path):
    return output_locks([path])
