"""How the report's figures are drawn: shared between this process and a helper, queued so that every study's
figures are drawn together, and drawn again only when what they are drawn from has changed.

Nothing here imports matplotlib: ``salrl reproduce`` starts the helper (:func:`drawing_helper`) before it imports
the report's own modules, so that the two processes import at the same time.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any, TypeVar

from salrl.utils import atomic_write_bytes

__all__ = [
    "DRAWN_NAME",
    "DrawingBlock",
    "SharedDrawing",
    "draw_shared",
    "drawing_helper",
    "figure_key",
    "reuse_or_draw",
]

T = TypeVar("T")

_HELPER_START = 2
"""A helper process's start-up (an interpreter importing matplotlib and the data, ≈ 1.7 s) in figures' worth."""


@dataclass(frozen=True)
class SharedDrawing:
    """A set of figures drawn as ``draw(items)``, one item at a time on whichever process is free (calling it is
    :func:`draw_shared`). Given to :func:`reuse_or_draw` inside a :func:`drawing_helper` block, the set is not
    drawn then but queued, and the block draws every study's sets together (:meth:`DrawingBlock.finish`)."""

    draw: Callable[[Sequence[Any]], list[Path]]
    """Draws some items, returns the paths written; picklable (module-level, or a ``functools.partial`` of one)."""
    items: tuple[Any, ...]
    workers: int

    def __call__(self) -> list[Path]:
        return draw_shared(self.draw, self.items, self.workers)


@dataclass
class _Queued:
    drawing: SharedDrawing
    fig_dir: Path
    key: str
    record: Path
    paths: list[Path]
    """The list :func:`reuse_or_draw` returned, filled when the set is drawn."""


class DrawingBlock:
    """The figure helper of a :func:`drawing_helper` block, and the sets of figures queued for it."""

    def __init__(self) -> None:
        self.pool: Any = None
        self.queued: list[_Queued] = []
        self.used = False
        """Whether the helper was given a figure (if not, it is stopped at the end rather than waited for)."""

    def start(self) -> None:
        """Start the helper now: it imports matplotlib and the figures' code while this process works out the
        claims (about 1.7 s that no figure would otherwise wait for)."""
        from salrl.processes import interrupts_deferred, spawn_pool  # noqa: PLC0415

        if self.pool is None:
            self.pool = spawn_pool(1, image=False)
            with interrupts_deferred():  # submit() starts the helper
                self.pool.submit(_prepare_helper)

    def finish(self) -> None:
        """Draw every queued set, this process and the helper together (the helper takes items from the front of
        one queue of all of them, this process from the back, so that neither idles while a figure is left),
        then record each set (:func:`reuse_or_draw`) and fill the lists it returned."""
        from salrl.processes import interrupts_deferred  # noqa: PLC0415

        queued, self.queued = self.queued, []
        jobs = [(k, item) for k, entry in enumerate(queued) for item in entry.drawing.items]
        if not jobs:
            return
        self.start()
        self.used = True
        with interrupts_deferred():
            futures = [self.pool.submit(queued[k].drawing.draw, [item]) for k, item in jobs]
        drawn: dict[int, list[Path]] = {}
        for j in reversed(range(len(jobs))):
            if not futures[j].cancel():  # the helper has it: every earlier job is taken too
                break
            k, item = jobs[j]
            drawn[j] = queued[k].drawing.draw([item])
        for j, (k, _) in enumerate(jobs):
            queued[k].paths.extend(drawn[j] if j in drawn else futures[j].result())
        for entry in queued:
            _write_record(entry.fig_dir, entry.record, entry.key, entry.paths)

    def close(self, failed: bool) -> None:
        """Stop the helper: at once after a failure or when it never drew (every figure was reused, say: its
        imports need not finish), else once it is idle."""
        from salrl.processes import stop_pool  # noqa: PLC0415

        if self.pool is not None:
            if failed or not self.used:
                stop_pool(self.pool)
            else:
                self.pool.shutdown(wait=True)
            self.pool = None


def _prepare_helper() -> None:
    # The quadrotor's figure code and matplotlib: the helper takes the queue from its front, where the first
    # study's figures are; an item of another study imports its own module when it is unpickled.
    import salrl.reporting.figures  # noqa: F401, PLC0415


_BLOCKS: list[DrawingBlock | None] = []
"""The innermost :func:`drawing_helper` block (None: one with the helper disabled)."""


@contextmanager
def drawing_helper(enabled: bool = True) -> Iterator[DrawingBlock | None]:
    """A block whose figures are drawn by this process and one helper process, started at once and kept for the
    block (``salrl reproduce`` wraps its whole report in one). Inside it, :func:`reuse_or_draw` queues each set
    of figures that needs drawing (a :class:`SharedDrawing`) and returns at once, so that a report works out
    its claims while the helper starts; :meth:`DrawingBlock.finish` (called by the block's end if not before)
    then draws all of them together, with no pause between one study's figures and the next. One helper, not
    one per worker: two processes keep both of the machine's cores busy, and every process that draws holds
    matplotlib and the figures' data (about 70 MiB more). ``enabled=False`` (``--workers 1``) draws each set
    in this process when it is asked for. Ctrl-C and errors stop the helper at once; a set queued but not
    drawn has no record, so the next run draws it.
    """
    if not enabled:
        _BLOCKS.append(None)
        try:
            yield None
        finally:
            _BLOCKS.pop()
        return
    block = DrawingBlock()
    _BLOCKS.append(block)
    failed = True
    try:
        block.start()
        yield block
        block.finish()
        failed = False
    finally:
        _BLOCKS.pop()
        block.close(failed)


def draw_shared(draw: Callable[[Sequence[T]], list[Path]], items: Sequence[T], workers: int) -> list[Path]:
    """``draw(items)``, shared with a helper process when ``workers`` > 1; the paths in the order of ``items``.

    Figures are drawn on one core each (matplotlib is single-threaded). The helper draws the tail of ``items``
    (``(len(items) − 2) // 2`` of them, for its start-up) while this process draws the rest (inside a
    :func:`drawing_helper` block, :func:`reuse_or_draw` queues a :class:`SharedDrawing` instead, and the block
    shares its items one by one). ``draw`` must be picklable (a module-level function, or a
    ``functools.partial`` of one) and its output must not depend on which process runs it. Ctrl-C and errors
    stop the helper at once (:func:`salrl.processes.stop_pool`).
    """
    if workers < 2 or len(items) < 2:
        return draw(items)
    from salrl.processes import interrupts_deferred, spawn_pool, stop_pool  # noqa: PLC0415

    share = (len(items) - _HELPER_START) // 2
    if share <= 0:
        return draw(items)
    head, tail = items[: len(items) - share], items[len(items) - share :]
    helper = spawn_pool(1, image=False)
    try:
        with interrupts_deferred():
            helped = helper.submit(draw, tail)
        paths = draw(head)
        paths += helped.result()
    except BaseException:
        stop_pool(helper)
        raise
    helper.shutdown(wait=True)
    return paths


# --------------------------------------------------------------------------------------------
# Reuse: a figure is drawn again only when what it is drawn from has changed
# --------------------------------------------------------------------------------------------
DRAWN_NAME = ".drawn.json"
"""The record, in a figures folder, of what its figures were drawn from and of every file drawn."""

_VOLATILE_MANIFEST_KEYS = ("timings", "provenance")
"""Manifest entries no figure reads, which every run rewrites (its run times, its command line)."""


@cache
def _code_digest() -> str:
    """sha256 of every module of the installed salrl and of matplotlib's version: a change to the code that
    draws a figure, or to anything it calls, invalidates every recorded figure."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(f"matplotlib {metadata.version('matplotlib')}\0".encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def figure_key(files: Sequence[Path], *parts: Any) -> str:
    """A digest of what a set of figures is drawn from: the bytes of ``files`` (a missing one counts as such),
    ``parts`` as canonical JSON (the reporting seed, the stems asked for, ...) and the code that draws them. A
    ``manifest.json`` among ``files`` is read without the entries every run rewrites and no figure reads."""
    digest = hashlib.sha256(_code_digest().encode())
    for path in files:
        digest.update(b"\0" + Path(path).name.encode() + b"\0")
        if not Path(path).is_file():
            digest.update(b"missing")
        elif Path(path).name == "manifest.json":
            manifest = json.loads(Path(path).read_text(encoding="utf-8"))
            stable = {k: v for k, v in manifest.items() if k not in _VOLATILE_MANIFEST_KEYS}
            digest.update(json.dumps(stable, sort_keys=True).encode())
        else:
            digest.update(Path(path).read_bytes())
    digest.update(json.dumps(parts, sort_keys=True, default=str).encode())
    return digest.hexdigest()


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def reuse_or_draw(fig_dir: Path, key: str, draw: Callable[[], list[Path]], record: str = DRAWN_NAME) -> list[Path]:
    """The figures in ``fig_dir`` if they were drawn from ``key`` and are still as written; else ``draw()``.

    A resumed run whose results are byte-identical (every unit reused, or one recomputed to the same bytes)
    then writes its report without drawing a figure. ``fig_dir/.drawn.json`` records the key and the sha256 of
    every file drawn; it is removed before drawing and written after, so an interrupted drawing is never taken
    for a finished one, and a figure edited or deleted since is drawn again with the others. Sets of figures
    that share a folder keep one ``record`` each.
    """
    fig_dir = Path(fig_dir)
    record_path = fig_dir / record
    try:
        previous = json.loads(record_path.read_text(encoding="utf-8"))
        if previous["key"] == key:
            paths = [fig_dir / name for name in previous["files"]]
            hashes = previous["files"].values()
            if all(p.is_file() and _file_sha256(p) == h for p, h in zip(paths, hashes, strict=True)):
                return paths
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # no record, or not one of ours: draw
    record_path.unlink(missing_ok=True)
    block = _BLOCKS[-1] if _BLOCKS else None
    if block is not None and isinstance(draw, SharedDrawing) and draw.workers > 1:
        queued = _Queued(draw, fig_dir, key, record_path, [])
        block.queued.append(queued)
        return queued.paths
    paths = draw()
    _write_record(fig_dir, record_path, key, paths)
    return paths


def _write_record(fig_dir: Path, record_path: Path, key: str, paths: Sequence[Path]) -> None:
    drawn = {"key": key, "files": {p.name: _file_sha256(p) for p in paths if p.parent == fig_dir}}
    atomic_write_bytes(record_path, json.dumps(drawn, indent=1).encode(), make_parents=True)
