"""Shared command-line plumbing: one clear line and exit code 2 for every user error.

* Every message goes through consoles with markup **off**: a path, a ``--set`` value or a file's metadata that
  happens to contain ``[red]`` or ``[/x]`` is shown as typed and can never raise ``MarkupError``. Styling is
  applied to our own prefixes only (:class:`rich.text.Text` spans).
* :func:`run_guarded` turns a user error (``UserError``, ``ValueError``, ``OSError``) into one ``error:`` line and
  exit code 2; an unexpected exception into one ``error:`` line naming its cause, with the full traceback in a log
  file (inside the folder the command owns, else the system temp folder) whose path is printed; Ctrl-C into one
  line and exit code 130.
* :class:`OutputFolder` is the command's claim on its output folder: an exclusive ``flock`` (a second run is
  refused, naming the holder), leftovers of interrupted atomic writes removed, and on failure the folder put back
  as it was found (what this run created and left empty is removed).
* Python warnings are printed as one ``warning:`` line each, every distinct message once.
"""

from __future__ import annotations

import errno
import os
import shlex
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any, NoReturn, TextIO, TypeVar

import typer
from rich.console import Console
from rich.text import Text

__all__ = [
    "OutputFolder",
    "check_out_path",
    "UserError",
    "console",
    "err_console",
    "fail",
    "install_warning_format",
    "note",
    "quadrotor_env",
    "run_guarded",
    "warn",
]

T = TypeVar("T")

console = Console(markup=False, highlight=False, emoji=False)
err_console = Console(stderr=True, markup=False, highlight=False, emoji=False)


class UserError(Exception):
    """A problem with what the user asked for (bad option, file, folder): reported without a traceback."""


def _line(prefix: str, style: str, message: str) -> Text:
    text = Text(prefix, style=style)
    text.append(" " + " ".join(str(message).split()))
    return text


def fail(message: str) -> NoReturn:
    """Print ``error: message`` (one line, shown as typed) on stderr and exit with code 2."""
    err_console.print(_line("error:", "bold red", message), soft_wrap=True)
    raise typer.Exit(code=2)


def warn(message: str) -> None:
    err_console.print(_line("warning:", "bold yellow", message), soft_wrap=True)


def note(message: str) -> None:
    err_console.print(_line("note:", "bold", message), soft_wrap=True)


_shown_warnings: set[str] = set()


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    text = " ".join(str(message).split())
    if text not in _shown_warnings:
        _shown_warnings.add(text)
        warn(text)


def install_warning_format() -> None:
    """Show every Python warning as one ``warning:`` line, each distinct message once per command."""
    warnings.showwarning = _show_warning  # the filters stay Python's: only the format and the de-duplication change


def describe_os_error(exc: OSError) -> str:
    """An ``OSError`` as one line that names the file (``ENOSPC`` included)."""
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "no space left on device"
    if exc.filename is not None:
        target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 else str(exc.filename)
        return f"{target}: {reason}"
    return str(exc) if not exc.strerror else reason


def _traceback_log(exc: BaseException, log_dir: Path | None) -> Path | None:
    """Write the full traceback to ``log_dir/salrl-error-<time>.log`` (else the system temp folder)."""
    text = "".join(traceback.format_exception(exc))
    header = f"salrl {' '.join(shlex.quote(a) for a in sys.argv[1:])}\npid {os.getpid()}\n\n"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for folder in (log_dir, Path(tempfile.gettempdir())):
        if folder is None or not folder.is_dir():
            continue
        try:
            fd, name = tempfile.mkstemp(prefix=f"salrl-error-{stamp}-", suffix=".log", dir=folder)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(header + text)
            return Path(name)
        except OSError:
            continue
    return None


def _cause(exc: BaseException) -> str:
    """The innermost cause of an exception chain, as ``Type: message``."""
    inner = exc
    while inner.__cause__ is not None:
        inner = inner.__cause__
    if inner is exc:
        return f"{type(exc).__name__}: {exc}"
    return f"{exc} (cause: {type(inner).__name__}: {inner})" if str(inner) not in str(exc) else str(exc)


def _silence_shutdown_noise() -> None:
    # After Ctrl-C, finalizers (llvmlite's, a pool's) may raise while the interpreter shuts down and print an
    # "Exception ignored in ..." traceback; the interruption has been reported already.
    sys.unraisablehook = lambda unraisable: None


def run_guarded(func: Callable[..., T], *args: Any, log_dir: Path | None = None, **kwargs: Any) -> T:
    """Call ``func``; a user error becomes one ``error:`` line (exit 2), an unexpected one an ``error:`` line with
    the traceback's log file (exit 1), Ctrl-C one line (exit 130). ``log_dir``: where the command may write."""
    try:
        return func(*args, **kwargs)
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        _silence_shutdown_noise()
        err_console.print("interrupted: finished work is kept; run the same command again to resume")
        sys.exit(130)
    except (UserError, ValueError) as exc:
        fail(str(exc))
    except ModuleNotFoundError as exc:  # an optional dependency the command needs
        fail(f"this needs the optional package {exc.name!r}, which is not installed (pip install {exc.name})")
    except OSError as exc:
        fail(describe_os_error(exc))
    except MemoryError:
        fail("out of memory; lower the budget (--seeds, --set ...) or run on a larger machine")
    except RecursionError as exc:
        _unexpected(exc, log_dir)
    except Exception as exc:  # noqa: BLE001  (any bug: one line, traceback to a file)
        _unexpected(exc, log_dir)


def _unexpected(exc: BaseException, log_dir: Path | None) -> NoReturn:
    path = _traceback_log(exc, log_dir)
    where = f"; full traceback in {path}" if path is not None else ""
    err_console.print(_line("error:", "bold red", f"unexpected failure: {_cause(exc)}{where}"), soft_wrap=True)
    raise typer.Exit(code=1)


# --------------------------------------------------------------------------------------------- output folders
def check_out_path(out: Path, option: str = "--out") -> None:
    """Refuse an output path that is a broken link, a link loop or exists as something other than a folder."""
    try:
        info = os.stat(out)
    except FileNotFoundError:
        if os.path.islink(out):
            raise UserError(f"{option} {out}: a symbolic link to a missing folder") from None
        return
    except OSError as exc:  # ELOOP (a link loop), ENOTDIR (a file on the way), EACCES, ...
        raise UserError(f"{option} {out}: cannot be used ({describe_os_error(exc)})") from None
    import stat  # noqa: PLC0415

    if not stat.S_ISDIR(info.st_mode):
        raise UserError(f"{option} {out}: exists and is not a folder")


class OutputFolder:
    """The command's claim on ``path``: locked, cleaned of stale temporary files, restored on failure.

    ``with OutputFolder(path):`` creates ``path`` if needed, takes its :class:`~salrl.utils.FolderLock` (a
    second run is refused with :class:`UserError`, naming the holder's pid and command), and removes the
    ``.NAME.XXXX.tmp`` files an interrupted atomic write left behind (no one else can be writing them while we
    hold the lock). If the body raises, every folder this run created that is empty again is removed, so a
    refused or failed command leaves the tree as it found it.
    """

    def __init__(self, path: Path) -> None:
        from salrl.utils import FolderLock  # noqa: PLC0415

        self.path = Path(path)
        self._lock = FolderLock(self.path)
        self._existed: set[Path] = set()
        self._missing: list[Path] = []

    def __enter__(self) -> OutputFolder:
        from salrl.utils import FolderLockedError  # noqa: PLC0415

        self._existed = _existing_dirs(self.path)
        self._missing = _missing_parents(self.path)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise UserError(f"{self.path}: exists and is not a folder") from None
        except OSError as exc:
            raise UserError(f"cannot create output folder {self.path}: {describe_os_error(exc)}") from None
        try:
            self._lock.__enter__()
        except FolderLockedError as exc:
            raise UserError(str(exc.strerror)) from None
        except OSError as exc:
            self._restore()
            raise UserError(f"output folder {self.path} is not writable: {describe_os_error(exc)}") from None
        remove_stale_temporaries(self.path)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        self._lock.__exit__(exc_type, exc, tb)
        if exc_type is not None:
            self._restore()

    def _restore(self) -> None:
        """Remove the folders this run created that are empty (deepest first)."""
        created = [p for p in _existing_dirs(self.path) if p not in self._existed]
        for folder in sorted(created, key=lambda p: len(p.parts), reverse=True) + self._missing:
            with suppress(OSError):
                folder.rmdir()


def _existing_dirs(path: Path) -> set[Path]:
    """Every folder inside ``path`` (``path`` included, if it exists)."""
    out: set[Path] = set()
    if path.is_dir():
        out.add(path)
        for root, dirs, _ in os.walk(path):
            out.update(Path(root) / d for d in dirs)
    return out


def _missing_parents(path: Path) -> list[Path]:
    """The folders ``path.mkdir(parents=True)`` would create, deepest first (``path`` itself included)."""
    missing = []
    while not os.path.lexists(path) and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the ``.NAME.XXXX.tmp`` files :func:`salrl.utils.atomic_write` leaves when killed mid-write, in
    ``folder`` and its subfolders. Only call it while holding the folder's lock."""
    from salrl.utils import is_atomic_temporary  # noqa: PLC0415

    removed = []
    for root, _, files in os.walk(folder):
        for name in files:
            if is_atomic_temporary(name):
                with suppress(OSError):
                    (Path(root) / name).unlink()
                    removed.append(Path(root) / name)
    return removed


QUADROTOR_ENVS = {"salrl/Quadrotor1D-v0": "quadrotor", "salrl/Quadrotor1DContinuous-v0": "quadrotor-continuous"}
"""The Gymnasium id of each quadrotor a command's ``--env`` may name, and its short name."""


def quadrotor_env(env: str) -> str | None:
    """``--env`` (a short name or a Gymnasium id) as ``quadrotor`` or ``quadrotor-continuous``; None for anything
    else, which each command refuses in its own words."""
    from salrl.envs.registration import resolve_env_id  # noqa: PLC0415  (gymnasium loads only when a command runs)

    try:
        return QUADROTOR_ENVS.get(resolve_env_id(env))
    except ValueError:
        return None
