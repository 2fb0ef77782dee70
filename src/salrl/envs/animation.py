"""Animations from RGB frames: GIF (Pillow) and MP4 (ffmpeg) files, GIF bytes, and a viewer for ``render_mode="human"``.

Frames are ``(H, W, 3)`` uint8 arrays such as :func:`salrl.envs.rendering.quadrotor_frame` returns;
all frames of one animation must have the same shape.

GIF encoding is deterministic: the same frames and fps give byte-identical output. GIF stores at
most 256 colours, chosen here without Pillow's adaptive quantiser: when all frames together use at
most 256 distinct colours (every frame of :mod:`salrl.envs.rendering` does: it has about a dozen)
the palette is exactly those colours, sorted, and the encoding is lossless; otherwise every pixel
is rounded to a fixed 6 × 7 × 6 colour cube (252 colours, no dithering), which is deterministic but
coarse. Pillow merges consecutive identical frames into one frame shown for their summed duration,
so a file read back may hold fewer frames than were given; its playing time is unchanged. GIF
delays are whole centiseconds (Pillow rounds 1000/fps ms down to 10 ms steps), and most browsers
show delays under 2 cs as 10 cs, so above 50 fps a GIF plays slower than asked.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from salrl.utils import atomic_write

__all__ = ["MAX_FPS", "SUPPORTED_SUFFIXES", "HumanViewer", "gif_bytes", "save_animation"]

SUPPORTED_SUFFIXES = (".gif", ".mp4")
"""File types :func:`save_animation` writes."""
MAX_FPS = 60
"""Largest frame rate accepted."""

_FFMPEG_MISSING = "writing .mp4 needs ffmpeg on PATH; write a .gif instead"
# The fallback palette for frames with more than 256 colours: levels per channel of a colour cube.
_CUBE_LEVELS = (6, 7, 6)


# ---------------------------------------------------------------------------------------------- validation
def _check_fps(fps: int) -> int:
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= MAX_FPS:
        raise ValueError(f"fps must be an integer in 1..{MAX_FPS}, got {fps!r}")
    return int(fps)


def _check_frame(frame: Any, index: int, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``frame`` as a C-contiguous (H, W, 3) uint8 array (of ``shape`` if given), or ValueError."""
    if not isinstance(frame, np.ndarray):
        raise ValueError(f"frame {index} is a {type(frame).__name__}, expected a numpy array (H, W, 3) uint8")
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3 or 0 in frame.shape:
        raise ValueError(f"frame {index} has shape {frame.shape} dtype {frame.dtype}, expected (H, W, 3) uint8")
    if shape is not None and frame.shape != shape:
        raise ValueError(f"frame {index} has shape {frame.shape}, but frame 0 has {shape}; all must be equal")
    return np.ascontiguousarray(frame)


def _check_frames(frames: Sequence[np.ndarray] | Iterable[np.ndarray]) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray) and frames.ndim == 3:
        raise ValueError("frames must be a sequence of (H, W, 3) arrays, got a single frame; wrap it in a list")
    checked: list[np.ndarray] = []
    for index, frame in enumerate(frames):
        checked.append(_check_frame(frame, index, checked[0].shape if checked else None))
    if not checked:
        raise ValueError("an animation needs at least one frame, got none")
    return checked


# ---------------------------------------------------------------------------------------------- GIF
def _packed(frame: np.ndarray) -> np.ndarray:
    """An (H, W, 3) frame's colours as 24-bit integers."""
    return (frame[..., 0].astype(np.uint32) << 16) | (frame[..., 1].astype(np.uint32) << 8) | frame[..., 2]


def _palette_indices(frames: list[np.ndarray]) -> tuple[list[np.ndarray], bytes]:
    """Every frame as (H, W) palette indices, and the palette as RGB bytes (deterministic; see the module doc)."""
    # One frame packed at a time, twice over, rather than all of them at once: four bytes a pixel for every frame
    # of a flight (about 60 MB) is more than the frames themselves.
    present = np.zeros(1 << 24, dtype=bool)
    for f in frames:
        present[_packed(f)] = True
    colours = np.flatnonzero(present)
    if len(colours) <= 256:
        lookup = np.zeros(1 << 24, dtype=np.uint8)
        lookup[colours] = np.arange(len(colours), dtype=np.uint8)
        rgb = np.stack([(colours >> 16) & 255, (colours >> 8) & 255, colours & 255], axis=1).astype(np.uint8)
        return [lookup[_packed(f)] for f in frames], rgb.tobytes()
    nr, ng, nb = _CUBE_LEVELS
    levels = [np.round(np.arange(n) * 255 / (n - 1)).astype(np.uint8) for n in _CUBE_LEVELS]
    cube = np.stack(np.meshgrid(*levels, indexing="ij"), axis=-1).reshape(-1, 3)
    indices = []
    for f in frames:
        q = [
            np.rint(f[..., c].astype(np.float32) * ((n - 1) / 255)).astype(np.uint8) for c, n in enumerate((nr, ng, nb))
        ]
        indices.append((q[0] * (ng * nb) + q[1] * nb + q[2]).astype(np.uint8))
    return indices, cube.tobytes()


def _write_gif(frames: list[np.ndarray], fps: int, fh: BinaryIO) -> None:
    """Encode validated ``frames`` as a looping GIF into ``fh``."""
    from PIL import Image  # noqa: PLC0415  (Pillow only when an animation is written)

    indices, palette = _palette_indices(frames)
    images = []
    for idx in indices:
        image = Image.fromarray(idx)
        image.putpalette(palette)
        images.append(image)
    images[0].save(
        fh,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=1000 / fps,
        loop=0,
        optimize=False,
    )


def gif_bytes(frames: Sequence[np.ndarray] | Iterable[np.ndarray], fps: int) -> bytes:
    """The GIF that :func:`save_animation` would write, in memory (e.g. for a base64 ``data:image/gif`` URI)."""
    fps = _check_fps(fps)
    checked = _check_frames(frames)
    buffer = io.BytesIO()
    _write_gif(checked, fps, buffer)
    return buffer.getvalue()


# ---------------------------------------------------------------------------------------------- MP4
def _write_mp4(ffmpeg: str, frames: list[np.ndarray], fps: int, fh: BinaryIO) -> None:
    """Pipe raw RGB frames to ffmpeg (no shell), which writes an H.264/yuv420p-style MP4; copy it into ``fh``.

    ffmpeg needs a seekable output for a regular MP4, so it writes into a private temporary folder
    and the result is copied into ``fh`` (the atomic temporary file of :func:`save_animation`).
    Odd sizes are padded by one pixel (yuv420p needs even ones); the codec is ffmpeg's default for
    MP4 (libx264 where it is built in).
    """
    height, width = frames[0].shape[:2]
    with tempfile.TemporaryDirectory(prefix="salrl-mp4-") as folder:
        out = Path(folder) / "animation.mp4"
        command = [
            ffmpeg,
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{width}x{height}",
            "-r",
            str(fps),
            "-i",
            "-",
            "-an",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            str(out),
        ]
        result = subprocess.run(  # a fixed argument list, no shell
            command, input=b"".join(f.tobytes() for f in frames), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        if result.returncode != 0 or not out.exists():
            lines = result.stderr.decode(errors="replace").strip().splitlines()
            detail = lines[-1] if lines else "no message"
            raise RuntimeError(f"ffmpeg failed (exit status {result.returncode}): {detail}")
        with out.open("rb") as src:
            shutil.copyfileobj(src, fh)


# ---------------------------------------------------------------------------------------------- files
def save_animation(frames: Sequence[np.ndarray] | Iterable[np.ndarray], path: str | os.PathLike[str], fps: int) -> Path:
    """Write ``frames`` as an animation at ``path``: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg on PATH).

    The file is written atomically (:func:`salrl.utils.atomic_write`): a temporary file in the same
    folder is renamed over ``path`` only once complete, so a failure leaves any previous file at
    ``path`` untouched and no temporary file behind. Frames are validated before anything is
    written: at least one, all ``(H, W, 3)`` uint8 of one shape; ``fps`` an integer in 1..60. Bad
    input raises ``ValueError``; a failing ffmpeg raises ``RuntimeError``. Returns the path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise ValueError(
            f"cannot write animation {path.name!r}: supported suffixes are {', '.join(SUPPORTED_SUFFIXES)}"
        )
    ffmpeg = shutil.which("ffmpeg") if suffix == ".mp4" else None
    if suffix == ".mp4" and ffmpeg is None:
        raise ValueError(_FFMPEG_MISSING)
    fps = _check_fps(fps)
    checked = _check_frames(frames)
    if ffmpeg is not None:
        exe = ffmpeg
        return atomic_write(path, lambda fh: _write_mp4(exe, checked, fps, fh))
    return atomic_write(path, lambda fh: _write_gif(checked, fps, fh))


# ---------------------------------------------------------------------------------------------- human viewer
def _backend_is_interactive(backend: str) -> bool:
    """Whether matplotlib backend ``backend`` opens windows (Agg, PDF, … and notebook-inline do not)."""
    from matplotlib.backends import BackendFilter, backend_registry  # noqa: PLC0415  (matplotlib only when shown)

    name = backend.lower()
    if name in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE):
        return False
    return "inline" not in name


class HumanViewer:
    """Shows frames in one matplotlib window, for Gymnasium's ``render_mode="human"``.

    ``show(frame)`` opens the window on first use and then updates the picture in place;
    ``close()`` closes it (``show`` afterwards opens a new one). The viewer imports
    ``matplotlib.pyplot`` only inside these methods, so importing this module selects no backend,
    and it never calls ``plt.ion()`` or changes rcParams.

    On a non-interactive backend (Agg on a headless machine, PDF, SVG, notebook-inline) ``show``
    does not fail: it validates the frame, keeps it as :attr:`last_frame` and does nothing else
    (no figure is created, so none accumulates). :attr:`last_frame` is kept on every backend.
    """

    def __init__(self, title: str = "salrl", scale: float = 2.0) -> None:
        self.title = title
        """Window title."""
        self.scale = float(scale)
        """Screen pixels per frame pixel (at the figure's dpi)."""
        self.last_frame: np.ndarray | None = None
        """A copy of the frame most recently passed to :meth:`show`."""
        self._figure: Any = None
        self._image: Any = None

    @property
    def is_open(self) -> bool:
        """Whether the viewer's window exists."""
        if self._figure is None:
            return False
        import matplotlib.pyplot as plt  # noqa: PLC0415  (pyplot only once a window was opened)

        return bool(plt.fignum_exists(self._figure.number))

    def show(self, frame: np.ndarray) -> None:
        """Display ``frame`` ((H, W, 3) uint8), opening the window if needed; a no-op on non-interactive backends."""
        frame = _check_frame(frame, 0)
        self.last_frame = frame.copy()
        import matplotlib.pyplot as plt  # noqa: PLC0415  (importing pyplot selects a backend: only when shown)

        if not _backend_is_interactive(str(plt.get_backend())):
            return
        if not self.is_open:
            self._open(plt, frame)
        elif self._image.get_array().shape != frame.shape:
            self._image.remove()
            self._image = self._figure.axes[0].imshow(frame, interpolation="nearest")
        else:
            self._image.set_data(frame)
        canvas = self._figure.canvas
        canvas.draw_idle()
        canvas.flush_events()

    def _open(self, plt: Any, frame: np.ndarray) -> None:
        height, width = frame.shape[:2]
        dpi = 100.0
        figure = plt.figure(figsize=(width * self.scale / dpi, height * self.scale / dpi), dpi=dpi)
        manager = figure.canvas.manager
        if manager is not None:
            manager.set_window_title(self.title)
        axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
        axes.set_axis_off()
        self._image = axes.imshow(frame, interpolation="nearest")
        self._figure = figure
        figure.show()

    def close(self) -> None:
        """Close the window if it is open (safe to call repeatedly)."""
        if self._figure is not None:
            import matplotlib.pyplot as plt  # noqa: PLC0415  (pyplot only once a window was opened)

            plt.close(self._figure)
        self._figure = None
        self._image = None
