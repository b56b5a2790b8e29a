"""Guards for every file a command writes (docs/reliability.md, "Your files are safe").

Three rules, enforced here and nowhere else:

1. **Outputs are checked before any work** (:func:`check_outputs`): the folder exists and can be
   written (probed by creating and removing a file there, which catches read-only mounts, ``/proc``
   and permissions alike), the target is not a folder or a special file (device, pipe, socket), and
   it is none of the command's inputs: not the same path, not the same file through a link, not
   another output of the same command (a sidecar included).
2. **One writer per output** (:class:`OutputLock`): a command holds ``.NAME.lock`` beside each output
   for its lifetime, with ``fcntl.flock``, which the kernel drops when the process ends however it
   ends (``kill -9`` included). A second writer exits 2 naming the first (its pid and command); a
   lock file left by a process that is gone is taken over with one warning line.
3. **Temporaries are named by their writer** (``.NAME.<pid>.<random>.tmp`` beside the target, see
   :func:`temp_beside`): every exit path removes its own, and taking a lock removes those of writers
   that are no longer running (:func:`clean_stale_temps`), so a killed run leaves nothing that the
   next run on the same output does not clear.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Iterable, Sequence

from .errors import BadInputError

try:  # POSIX; elsewhere a lock file created exclusively, with a pid liveness check
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["check_output_path", "check_outputs", "OutputLock", "hold_outputs", "temp_beside",
           "clean_stale_temps", "clean_stale_temps_in", "check_output_dir", "check_plot_path", "pid_alive", "warn"]


def warn(message: str) -> None:
    """One warning line on stderr (stdout may carry ``--json``)."""
    print(f"warpfiber: warning: {message}", file=sys.stderr)


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine (a zombie counts as running)."""
    if pid <= 0:
        return False
    if os.name == "nt":  # os.kill(pid, 0) would terminate it there; without psutil assume it runs
        try:
            import psutil
        except ImportError:
            return True
        return psutil.pid_exists(pid)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    except OSError:
        return False
    return True


# ---------------------------------------------------------------- temporaries

def temp_beside(path: Path) -> str:
    """An empty temporary file in ``path``'s folder (same file system, so ``os.replace`` is atomic),
    named ``.NAME.<pid>.<random>.tmp`` so that a later run can tell whether its writer still runs,
    with the permissions a plain ``open`` would give (mkstemp's are owner-only)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                               dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    return tmp


def _temp_owner(rest: str) -> int | None:
    """The writer's pid in the part of a temporary's name after ``.NAME.`` (``<pid>.<random>`` or
    ``ckpt.<pid>.<random>``); None for names of another shape."""
    parts = rest.split(".")
    if len(parts) in (2, 3) and parts[-2].isdigit() and (len(parts) == 2 or parts[0] == "ckpt"):
        return int(parts[-2])
    return None


def _dead(pid: int) -> bool:
    return pid != os.getpid() and not pid_alive(pid)


def _remove_temps(folder, stale) -> list[Path]:
    """Remove the ``*.tmp`` regular files of ``folder`` whose name ``stale(name)`` accepts."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        if e.name.endswith(".tmp") and e.is_file(follow_symlinks=False) and stale(e.name):
            try:
                os.unlink(e.path)
                removed.append(Path(e.path))
            except OSError:
                pass
    return removed


def clean_stale_temps(target: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of ``target`` and of its checkpoint (``target.ckpt``) whose writer is no
    longer running; returns what was removed. Also removes the pid-less ``.NAME.XXXXXXXX.tmp`` names
    of versions before 0.1.1 (the caller holds the output's lock, so no live writer owns them)."""
    target = Path(target)
    pre = f".{target.name}."

    def stale(name: str) -> bool:
        if not name.startswith(pre):
            return False
        rest = name[len(pre):-len(".tmp")]
        pid = _temp_owner(rest)
        if pid is not None:
            return _dead(pid)
        return ("." not in rest and len(rest) >= 6) or (rest.startswith("ckpt.") and "." not in rest[5:])

    return _remove_temps(target.parent if str(target.parent) else Path("."), stale)


def clean_stale_temps_in(folder: str | os.PathLike) -> list[Path]:
    """Remove every ``.NAME.<pid>.<random>.tmp`` in ``folder`` whose writer is no longer running
    (a folder of many outputs, such as a sweep's ``runs/``)."""
    def stale(name: str) -> bool:
        parts = name[:-len(".tmp")].split(".")
        return name.startswith(".") and len(parts) >= 4 and parts[-2].isdigit() and _dead(int(parts[-2]))

    return _remove_temps(folder, stale)


# ---------------------------------------------------------------- output checks

def _show(path) -> str:
    return os.fspath(path)


def check_output_path(path: str | os.PathLike, key: str | None = None, probe: bool = True) -> Path:
    """``path`` as a Path once it is known to be writable as a regular file: the folder exists and a
    file can be created in it, and the target, if it exists, is a regular file (or a link to one).
    BadInputError (exit 2) naming the path and ``key`` (the option or scene key that gave it).
    ``probe=False`` skips creating a file in the folder (the writer's own temporary will tell)."""
    s = os.fspath(path)
    if not s or "\x00" in s:
        raise BadInputError(f"not a usable file name: {s!r}", key=key)
    p = Path(s)
    if p.is_dir():
        raise BadInputError("is a folder, not a file: give a file name, e.g. "
                            f"{_show(p / ('out' + (p.suffix or '.h5')))}", file=s, key=key)
    if p.exists() and not p.is_file():
        raise BadInputError("exists and is not a regular file (a device, pipe or socket); warpfiber writes "
                            "only regular files: choose another name", file=s, key=key)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise BadInputError(f"the output folder {_show(folder)} {what}", file=s, key=key)
    if probe:
        _probe_writable(folder, s, key)
    return p


def _probe_writable(folder: Path, named: str, key: str | None) -> None:
    """Create and remove a file in ``folder``: the only reliable test of writability (``os.access`` is
    blind to read-only mounts, ``/proc``, ACLs). BadInputError naming ``named`` and ``key`` if refused."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".warpfiber-probe.{os.getpid()}.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise BadInputError(f"cannot write in the folder {_show(folder)}: {e.strerror or e}", file=named,
                            key=key) from None


def check_output_dir(path: str | os.PathLike, key: str | None = None) -> Path:
    """A folder a command will create or fill: not a file, its parent exists and can be written."""
    s = os.fspath(path)
    if not s or "\x00" in s:
        raise BadInputError(f"not a usable folder name: {s!r}", key=key)
    p = Path(s)
    if p.exists() and not p.is_dir():
        raise BadInputError("is a file, not a folder: give a folder name", file=s, key=key)
    target = p if p.is_dir() else (p.parent if str(p.parent) else Path("."))
    if not target.is_dir():
        raise BadInputError(f"the folder to hold it, {_show(target)}, does not exist", file=s, key=key)
    _probe_writable(target, s, key)
    return p


PLOT_FORMATS = ("png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def check_plot_path(path: str | os.PathLike, key: str) -> str:
    """The image format of a plot's file name (its suffix), or BadInputError listing the allowed ones."""
    suffix = Path(os.fspath(path)).suffix.lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise BadInputError(f'cannot tell the image format from the suffix "{Path(os.fspath(path)).suffix}"; use one '
                            f"of {', '.join('.' + f for f in PLOT_FORMATS)}", file=os.fspath(path), key=key)
    return suffix


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file: the same resolved path, or (both existing) the same inode."""
    a, b = os.fspath(a), os.fspath(b)
    if os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b)):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Iterable[tuple[str | os.PathLike, str | None]],
                  inputs: Iterable[str | os.PathLike | None] = ()) -> list[Path]:
    """Check every ``(path, key)`` of ``outputs`` with :func:`check_output_path`, and that no output is
    one of ``inputs`` or another output. Returns the paths. Call it before any long work."""
    inputs = [Path(i) for i in inputs if i]
    done: list[tuple[Path, str | None]] = []
    for path, key in outputs:
        p = check_output_path(path, key)
        for i in inputs:
            if same_file(p, i):
                raise BadInputError(f"this output would overwrite the command's own input {_show(i)}; "
                                    "choose another output name", file=_show(p), key=key)
        for q, qkey in done:
            if same_file(p, q):
                raise BadInputError(f"the same file is given twice as an output ({qkey or _show(q)} and "
                                    f"{key or _show(p)}); give each its own name", file=_show(p), key=key)
        done.append((p, key))
    return [p for p, _ in done]


def check_input_file(path: str | os.PathLike, what: str, key: str | None = None) -> Path:
    """An existing regular file to read; BadInputError saying what is wrong (missing, a folder, ...)."""
    s = os.fspath(path)
    p = Path(s)
    if p.is_dir():
        raise BadInputError(f"is a folder, not a {what}", file=s, key=key)
    if not p.exists():
        raise BadInputError(f"no such {what}", file=s, key=key)
    if not p.is_file():
        raise BadInputError(f"is not a regular file (a device, pipe or socket), so not a {what}", file=s, key=key)
    return p


# ---------------------------------------------------------------- one writer per output

class OutputLock:
    """An exclusive lock on ``target`` for one writer, held in ``.NAME.lock`` beside it.

    ``acquire()`` raises BadInputError (exit 2) naming the process that holds it; a lock file whose
    process is gone is taken over with a warning (:attr:`took_over` is what it said). ``release()``
    removes the lock file. Also a context manager.
    """

    def __init__(self, target: str | os.PathLike, command: str | None = None, folder: bool = False):
        self.target = Path(target)
        self.folder = folder  # the target is a folder (a sweep, a report), not a file
        self.path = self.target.with_name(f".{self.target.name}.lock")
        self.command = command if command is not None else " ".join(sys.argv)
        self.fd: int | None = None
        self.took_over: dict | None = None

    # the holder's identity, JSON in the lock file
    def _info(self) -> bytes:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": self.command[:500],
                           "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode()

    @staticmethod
    def _read(fd: int) -> dict:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            data = os.read(fd, 4096)
            return json.loads(data.decode()) if data.strip() else {}
        except (OSError, ValueError):
            return {}

    def _busy(self, info: dict) -> BadInputError:
        who = f"pid {info.get('pid', '?')}"
        if info.get("host") and info.get("host") != socket.gethostname():
            who += f" on {info['host']}"
        cmd = f" (`{info['command']}`, since {info.get('since', '?')})" if info.get("command") else ""
        return BadInputError(f"another warpfiber process, {who}{cmd}, is writing this output; wait for it to "
                             "finish or give another output name (two runs on one path would share a "
                             "checkpoint and the last to finish would silently win)", file=str(self.target))

    def acquire(self) -> "OutputLock":
        # the lock file is written beside the target: the target must be a usable output first, so
        # that no lock is ever created in a missing folder or next to a device node
        if self.folder:
            check_output_dir(self.target)
        else:
            check_output_path(self.target, probe=False)
        if fcntl is None:  # pragma: no cover
            return self._acquire_exclusive()
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise BadInputError(f"cannot write in the folder {_show(self.path.parent)}: {e.strerror or e}",
                                    file=str(self.target)) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # held by a live process
                info = self._read(fd)
                os.close(fd)
                raise self._busy(info) from None
            except OSError as e:  # a file system without locks (some network mounts): go on unguarded
                warn(f"{self.target}: the file system cannot lock ({e.strerror or e}); running without the "
                     "one-writer guard, so do not start a second run on this output")
                os.ftruncate(fd, 0)
                os.write(fd, self._info())
                self.fd = fd
                clean_stale_temps(self.target)
                return self
            # the previous holder may have removed the file between our open and our lock: then we
            # hold a lock on a name nobody sees; start again on the current file
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        old = self._read(fd)
        if old.get("pid") and old.get("pid") != os.getpid():
            self.took_over = old
            warn(f"{self.target}: took over the lock of pid {old['pid']}, which is no longer running "
                 "(it was killed or crashed); its temporary files are removed")
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, self._info())
        self.fd = fd
        clean_stale_temps(self.target)
        return self

    def _acquire_exclusive(self) -> "OutputLock":  # pragma: no cover - no fcntl
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                fd = os.open(self.path, os.O_RDONLY)
                info = self._read(fd)
                os.close(fd)
                if pid_alive(int(info.get("pid", 0) or 0)):
                    raise self._busy(info) from None
                self.took_over = info
                warn(f"{self.target}: took over the lock of pid {info.get('pid', '?')}, which is no longer running")
                os.unlink(self.path)
                continue
            os.write(fd, self._info())
            self.fd = fd
            clean_stale_temps(self.target)
            return self
        raise self._busy({})

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                os.unlink(self.path)  # while still holding it, so nobody locks a name being removed
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


@contextmanager
def hold_outputs(targets: Sequence[str | os.PathLike | None], command: str | None = None, folders: bool = False):
    """Lock every target (None entries skipped; ``folders``: they are folders) for the block; all
    are released on any exit."""
    with ExitStack() as stack:
        locks = [stack.enter_context(OutputLock(t, command, folders)) for t in targets if t]
        yield locks
