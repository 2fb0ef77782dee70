"""Small shared helpers: atomic file writes, the lock of an output folder, and machine-independent inner
products."""

from __future__ import annotations

import errno
import math
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

__all__ = [
    "FolderLock",
    "FolderLockedError",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_npz",
    "dot",
    "is_atomic_temporary",
    "norm",
]


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀb of two float vectors, correctly rounded (``math.fsum`` of the exact-per-element products).

    numpy's ``a @ b`` and ``np.linalg.norm`` call the BLAS, whose kernel, and with it the order of the sum and
    the last bit of the result, depends on the CPU (an AVX-512 machine sums in other lanes than an AVX2 one).
    The projection's λ (eq. 3) and the stopping gap are computed with this instead, so that a run gives the
    same bits on every machine; for the feature vectors of AL (hundreds to thousands of entries) it costs
    microseconds per iteration.
    """
    return math.fsum(np.multiply(a, b, dtype=np.float64).ravel().tolist())


def norm(a: np.ndarray) -> float:
    """‖a‖₂ from :func:`dot` (machine-independent)."""
    return math.sqrt(dot(a, a))


_TEMPORARY = re.compile(r"\..+\.[A-Za-z0-9_]{6,}\.tmp")
"""The names :func:`atomic_write` gives its temporary files (``.NAME.XXXXXXXX.tmp``, mkstemp's random part)."""


def is_atomic_temporary(name: str) -> bool:
    """Whether a file name is one of :func:`atomic_write`'s temporary files (left behind only by a killed run)."""
    return _TEMPORARY.fullmatch(name) is not None


def _file_mode() -> int:
    # mkstemp creates 0600; give the final file the mode open() would (0666 minus the umask).
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(
    path: str | os.PathLike[str],
    write: Callable[[BinaryIO], object],
    make_parents: bool = False,
    exclusive: bool = False,
) -> Path:
    """Write ``path`` through a temporary file in the same folder, fsync, then ``os.replace``.

    Either the complete new file is there or the previous state is untouched: an exception (or
    Ctrl-C) during ``write`` removes the temporary file and re-raises. ``make_parents`` creates
    missing parent folders first. ``exclusive`` never replaces an existing file: the finished
    temporary file is hard-linked to ``path``, which fails with ``FileExistsError`` if another
    writer got there first (two concurrent writers: exactly one wins). An ``OSError`` names
    ``path`` (a full disk reports which file could not be written).
    """
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    if exclusive and os.path.lexists(path):
        raise FileExistsError(errno.EEXIST, "exists", str(path))
    tmp: Path | None = None
    try:
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        tmp = Path(tmp_name)
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _file_mode())
        if exclusive:
            os.link(tmp, path)
            tmp.unlink()
        else:
            os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if exc.filename is None or Path(str(exc.filename)).name.startswith(f".{path.name}."):
            # OSError(errno, ...) picks the matching subclass (FileExistsError, ...)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
    return path


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable where the platform allows it (best effort)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(
    path: str | os.PathLike[str], data: bytes, make_parents: bool = False, exclusive: bool = False
) -> Path:
    return atomic_write(path, lambda fh: fh.write(data), make_parents, exclusive)


def atomic_write_npz(
    path: str | os.PathLike[str], arrays: dict[str, np.ndarray], compressed: bool = False, make_parents: bool = False
) -> Path:
    """``np.savez`` (no object arrays, so loadable with ``allow_pickle=False``) written atomically."""
    for name, value in arrays.items():
        if np.asarray(value).dtype.hasobject:
            raise ValueError(f"array {name!r} has dtype object; it could only be loaded with pickle")
    save = np.savez_compressed if compressed else np.savez
    # numpy's stubs take **arrays for the allow_pickle keyword
    return atomic_write(path, lambda fh: save(fh, **arrays), make_parents)  # type: ignore[arg-type]


class FolderLockedError(OSError):
    """Another live process holds the folder's lock; the message names it (pid and command line)."""


class FolderLock:
    """An exclusive ``fcntl.flock`` on ``folder/.salrl.lock``: one run per output folder.

    The lock file records the holder's pid and command line, so that a second run is refused with a
    message naming them. The kernel drops the lock when its holder exits, however it exits (a SIGKILL
    included), so a stale lock file never blocks a later run. Re-entrant within one process for the
    same folder (the command line and the runner may both take it).
    """

    NAME = ".salrl.lock"
    _held: dict[str, int] = {}

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self._owner = False

    def __enter__(self) -> FolderLock:
        import fcntl  # noqa: PLC0415  (POSIX only)
        import shlex  # noqa: PLC0415
        import sys  # noqa: PLC0415

        key = os.path.realpath(self.folder)
        if key in FolderLock._held:
            return self
        path = self.folder / self.NAME
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = " ".join(os.pread(fd, 4096, 0).decode("utf-8", "replace").split()) or "an unknown process"
                os.close(fd)
                raise FolderLockedError(
                    errno.EBUSY,
                    f"{self.folder} is in use by another salrl run ({holder}); wait for it to finish or use another "
                    "output folder",
                ) from None
            # The previous holder unlinks the file as it leaves: a lock on an unlinked file protects nothing.
            try:
                if os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        command = " ".join(shlex.quote(a) for a in ["salrl", *sys.argv[1:]])
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}: {command}\n".encode(), 0)
        FolderLock._held[key] = fd
        self._owner = True
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._owner:
            return
        fd = FolderLock._held.pop(os.path.realpath(self.folder))
        try:
            (self.folder / self.NAME).unlink()
        except OSError:
            pass
        os.close(fd)  # closing the descriptor releases the flock
        self._owner = False
