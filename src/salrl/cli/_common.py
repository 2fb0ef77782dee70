"""Shared command-line plumbing: one clear line and exit code 2 for every user error."""

from __future__ import annotations

import sys
from typing import NoReturn

import typer
from rich.console import Console

__all__ = ["UserError", "fail", "console", "err_console"]

console = Console()
err_console = Console(stderr=True)


class UserError(Exception):
    """A problem with what the user asked for (bad option, file, folder): reported without a traceback."""


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on stderr and exit with code 2."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code=2)


def run_guarded(func, *args, **kwargs):
    """Call ``func``, turning user errors (``UserError``, ``ValueError``, ``OSError``) into :func:`fail`."""
    try:
        return func(*args, **kwargs)
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        err_console.print("interrupted: finished work is kept; run the same command again to resume")
        sys.exit(130)
    except (UserError, ValueError, OSError) as exc:
        fail(str(exc))
