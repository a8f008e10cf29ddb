"""Files written so that nothing is ever half there: atomic text, bytes, JSON and figures.

Every file capsule-gym writes goes through :func:`write_bytes`: a temporary file in the
target folder, then ``os.replace``. A reader (or a resumed run) sees the old file or the new
one, never a truncated one. A temporary is named ``.<name>.<host>.<pid>.<random>.tmp`` after
the process writing it, and the writer removes it if the write fails; so
:func:`remove_stale_temporaries` can clear those a killed process left, and only those:
a file of the user's, or a temporary of a process still running (a training run writing a
checkpoint), is never touched.

:func:`lock_folder` holds a run folder for one process (an OS lock, released when the
process ends, however it ends).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from .config import ConfigError

TMP_SUFFIX = ".tmp"
#: this machine's name as it appears in temporary names (no dots, so that a name parses;
#: at most 32 characters, so that a temporary's name stays short)
HOST = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "localhost"
#: a temporary of :func:`temp_prefix`: ``.<anything>.<host>.<pid>.<mkstemp's random>.tmp``
_TEMP_NAME = re.compile(r"\..*\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[A-Za-z0-9_]+"
                        + re.escape(TMP_SUFFIX))


def temp_prefix(name: str) -> str:
    """The prefix of a temporary for ``name`` made by this process: ``.<name>.<host>.<pid>.``
    (``tempfile.mkstemp`` adds its random part and :data:`TMP_SUFFIX`)."""
    return f".{name}.{HOST}.{os.getpid()}."


def _write_with(path: Path, writer: Callable[[IO[bytes]], object]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=temp_prefix(path.name),
                               suffix=TMP_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    _write_with(path, lambda fh: fh.write(data))


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    write_bytes(path, text.encode("utf-8"))


def jsonable(x: Any) -> Any:
    """Plain JSON data: numpy scalars unwrapped, non-finite floats as null, paths as str."""
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [jsonable(v) for v in x.tolist()]
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating | float):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def write_json(path: Path, obj: Any) -> None:
    """``obj`` as indented JSON (see :func:`jsonable`), atomically."""
    write_atomic(path, json.dumps(jsonable(obj), indent=2) + "\n")


def save_figure(fig: Any, path: Path, dpi: float | None = None) -> None:
    """Render a matplotlib figure to PNG at ``path``, atomically."""
    _write_with(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi))


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (a process of another user counts)."""
    if pid <= 0:
        return True  # not a process of its own: never taken for a dead one
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:  # pragma: no cover - a pid beyond the platform's range
        return False
    return True


def is_stale_temporary(path: Path) -> bool:
    """Whether ``path`` is a temporary of :func:`write_bytes` whose writer is provably gone:
    its name carries this machine's name and the id of a process that no longer runs.

    Anything else is not stale: a file of another name (a user's ``.draft.tmp``), a
    temporary of this process or of a running one, one written on another machine (a shared
    folder: its process cannot be checked from here)."""
    m = _TEMP_NAME.fullmatch(Path(path).name)
    if m is None or m.group("host") != HOST:
        return False
    pid = int(m.group("pid"))
    return pid != os.getpid() and not _pid_alive(pid)


def remove_stale_temporaries(folder: Path) -> int:
    """Delete the temporaries of :func:`write_bytes` that processes killed mid-write left in
    ``folder`` (:func:`is_stale_temporary`); returns how many. Nothing else is touched."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in folder.glob(f".*{TMP_SUFFIX}"):
        if p.is_file() and is_stale_temporary(p):
            with contextlib.suppress(FileNotFoundError):  # its writer's own clean-up won
                p.unlink()
                n += 1
    return n


#: the lock file :func:`lock_folder` holds in a folder (hidden, and no checkpoint's name)
LOCK_NAME = ".capsule-gym.lock"


class FolderLocked(ConfigError):
    """The folder is held by another running process (:func:`lock_folder`)."""


def _holder(fd: int) -> str:
    """Who holds the lock, from what the holder wrote into the lock file."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8") or "{}")
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "another process (just starting)"
    return (f"{info.get('command', 'a process')} (pid {info.get('pid')} on host "
            f"{info.get('host')}, started {info.get('started')})")


@contextlib.contextmanager
def lock_folder(folder: str | os.PathLike[str], command: str) -> Iterator[Path]:
    """Hold ``folder`` for this process while the ``with`` block runs: an exclusive
    ``flock`` on ``folder/.capsule-gym.lock``, which records the holder (``command``, pid,
    host, start time in UTC).

    A second holder, in this process or another, gets :class:`FolderLocked`, one line
    naming the folder and the holder. The OS releases the lock when the holder ends, however
    it ends (a crash or ``kill -9`` leaves no stale lock); the file itself stays, empty of
    meaning until the next holder. Where ``fcntl`` is missing (Windows) nothing is locked.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield folder
        return
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderLocked(f"out: {folder} is in use by {_holder(fd)}; wait for it to "
                               "end, or choose another folder") from None
        os.ftruncate(fd, 0)
        started = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
        os.pwrite(fd, json.dumps({"command": command, "pid": os.getpid(),
                                  "host": socket.gethostname(),
                                  "started": started}).encode("utf-8"), 0)
        yield folder
    finally:
        os.close(fd)  # releases the lock
