"""The ``salrl`` command line (typer). Each command group lives in its own module."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="salrl",
    help="Self-corrective Apprenticeship Learning: reproduce the thesis, compare baselines, run SAL on your own data.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _register() -> None:
    import importlib

    # Each module adds its commands to ``app``; a missing optional module is skipped.
    for name in ("demo", "train", "reproduce", "bench"):
        try:
            module = importlib.import_module(f"salrl.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"salrl.cli.{name}":
                raise
            continue
        module.register(app)


_register()


def main() -> None:
    app()
