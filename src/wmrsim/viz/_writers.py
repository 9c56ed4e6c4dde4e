"""Frame writers of the animations: one-palette GIF and ffmpeg-piped MP4.

Both take a *renderer* — an object with ``size`` (w, h) [px], ``n`` frames, ``frame(i,
on_background=None) -> (rgba, robot_rect, trail_rect)`` (frames in order), ``sample()`` (a
frame with every colour the animation uses), ``label_rect`` and the ``canvas`` it draws on
(:class:`wmrsim.viz.animate._Renderer` and its subclasses) — and write the file whole or not
at all.
"""

from __future__ import annotations

import io
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .._files import atomic_write_bytes
from ..errors import InputError

__all__ = ["Quantizer", "write_gif", "write_mp4"]

_EXACT_COLORS = 48         # most frequent colours copied exactly into the palette


class Quantizer:
    """Map RGBA frames to one fixed palette, exactly where the palette has the colour.

    The palette (at most 255 colours; index 255 marks "not looked up yet") is built once
    from a sample frame: its ``_EXACT_COLORS`` most frequent colours (background white,
    grid, faces) copied exactly, the rest a median cut of the sample with entries close to
    an exact one dropped. Frames go through a lookup table indexed by the full 24-bit colour,
    filled lazily: a colour seen for the first time gets its nearest palette entry
    (Euclidean RGB), a palette colour itself. Unlike Pillow's fixed-palette ``quantize`` (6
    bits per channel, which turns white into (252, 252, 252)), palette colours stay exact;
    the cost is one gather per pixel (≈ 0.5 ms for 640 × 480).
    """

    _MISSING = 255

    def __init__(self, sample_rgba: np.ndarray):
        from PIL import Image

        h, w = sample_rgba.shape[:2]
        # opaque frames: the packed pixel 0xFFBBGGRR read as int32 is rgb − 2**24, which
        # ``np.take`` wraps onto the table of 2**24 entries with no masking
        self.opaque = bool(np.all(sample_rgba[..., 3] == 255))
        rgb = Image.fromarray(np.ascontiguousarray(sample_rgba[..., :3]), "RGB")
        counts = sorted(rgb.getcolors(maxcolors=w * h), key=lambda c: -c[0])
        k = self._MISSING
        if len(counts) <= k:
            entries = [c for _, c in counts]
        else:
            exact = [c for _, c in counts[:_EXACT_COLORS]]
            mc = rgb.quantize(k - len(exact), method=Image.Quantize.MEDIANCUT)
            flat = np.array(mc.getpalette()[: 3 * (k - len(exact))]).reshape(-1, 3)
            ex = np.array(exact, dtype=int)
            far = np.min(np.max(np.abs(flat[:, None, :] - ex[None, :, :]), axis=2), axis=1) > 4
            entries = exact + [tuple(int(v) for v in c) for c in flat[far]]
        self.palette = np.array(entries[:k], dtype=np.int64)            # (m, 3), m <= 255
        self.flat_palette = [int(v) for v in self.palette.ravel()]
        self.lut = np.full(1 << 24, self._MISSING, dtype=np.uint8)
        self.lut[self._pack(self.palette)] = np.arange(len(self.palette))

    @staticmethod
    def _pack(rgb: np.ndarray) -> np.ndarray:
        rgb = np.asarray(rgb, dtype=np.int64)
        return rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16)

    def __call__(self, rgba) -> np.ndarray:
        """Palette indices (h·w,) uint8 of an RGBA buffer of h·w pixels."""
        if self.opaque:
            key = np.frombuffer(rgba, dtype=np.int32)
        else:
            key = (np.frombuffer(rgba, dtype=np.uint32) & np.uint32(0xFFFFFF)).view(np.int32)
        idx = np.take(self.lut, key)
        miss = idx == self._MISSING
        if miss.any():
            where = np.flatnonzero(miss)
            keys = key[where]
            new = np.unique(keys).astype(np.int64) & 0xFFFFFF
            rgb = np.stack([new & 255, (new >> 8) & 255, (new >> 16) & 255], axis=1)
            d = ((rgb[:, None, :] - self.palette[None, :, :]) ** 2).sum(axis=2)
            self.lut[new] = np.argmin(d, axis=1)
            idx[where] = np.take(self.lut, keys)
        return idx



def _union(*rects):
    rs = [r for r in rects if r is not None and r[1] > r[0] and r[3] > r[2]]
    if not rs:
        return None
    return (min(r[0] for r in rs), max(r[1] for r in rs), min(r[2] for r in rs),
            max(r[3] for r in rs))


def write_gif(p: Path, renderer, fps: float, optimize: bool, progress, *,
              dirty_rects: bool = True) -> None:
    """Quantise, delta-encode and write the frames (all in memory, then one atomic write).

    Only the pixels that can have changed are quantised: the background's indices are kept
    (and updated where a trail segment is added); per frame the robot's and the label's
    rectangles are looked up. With ``optimize``, pixels equal to the previous frame's become
    the transparent index (255, never a palette colour), so LZW packs the unchanged area into
    long runs; frames keep "do not dispose" so the previous frame shows through.
    ``dirty_rects=False`` quantises and compares whole frames instead: the same bytes,
    slower (the reference the tests hold the fast path to).
    """
    from PIL import Image

    w, h = renderer.size
    n = renderer.n
    quant = Quantizer(renderer.sample())
    pal = quant.flat_palette + [255, 255, 255] * (256 - len(quant.palette))
    rgba = np.asarray(renderer.canvas.buffer_rgba())         # a view of the canvas
    bg_idx = quant(rgba).reshape(h, w)                        # background alone (after reset)

    def lookup(rect):
        r0, r1, c0, c1 = rect
        return quant(np.ascontiguousarray(rgba[r0:r1, c0:c1])).reshape(r1 - r0, c1 - c0)

    def add_to_background(rect):
        bg_idx[rect[0]:rect[1], rect[2]:rect[3]] = lookup(rect)

    label_rect = renderer.label_rect
    frames, prev, prev_rect = [], None, None
    for i in range(n):
        if dirty_rects:
            buf, robot_rect, trail_rect = renderer.frame(i, add_to_background)
            idx = bg_idx.copy()
            for rect in (robot_rect, label_rect):
                if rect[1] > rect[0] and rect[3] > rect[2]:
                    idx[rect[0]:rect[1], rect[2]:rect[3]] = lookup(rect)
            changed = _union(robot_rect, prev_rect, trail_rect, label_rect)
            prev_rect = robot_rect
        else:
            buf = renderer.frame(i)[0]
            idx = quant(buf).reshape(h, w)
            changed = (0, h, 0, w)
        if prev is None or not optimize:
            out = idx
        else:
            out = np.full((h, w), 255, dtype=np.uint8)
            if changed is not None:
                r0, r1, c0, c1 = changed
                a, b = idx[r0:r1, c0:c1], prev[r0:r1, c0:c1]
                out[r0:r1, c0:c1] = np.where(a != b, a, np.uint8(255))
        prev = idx
        im = Image.frombuffer("P", (w, h), out, "raw", "P", 0, 1)
        im.putpalette(pal)
        frames.append(im)
        if progress is not None:
            progress(i, n)
    stream = io.BytesIO()
    extra = {"transparency": 255} if optimize else {}
    frames[0].save(stream, format="GIF", save_all=True, append_images=frames[1:],
                   duration=1000.0 / fps, loop=0, optimize=False, disposal=1, **extra)
    atomic_write_bytes(p, stream.getvalue())


def write_mp4(p: Path, renderer, fps: float, progress, ffmpeg: str) -> None:
    """Pipe raw RGBA frames to ffmpeg (H.264, yuv420p) writing a temporary file, then rename.

    Interrupted (an error, Ctrl-C, the command line's SIGTERM), ffmpeg is killed and the
    temporary file removed. If this process is killed outright, ffmpeg sees EOF on its input
    and ends by itself, leaving its hidden temporary file beside the target (a scenario run
    writes into a staging folder that the next run removes).
    """
    w, h = renderer.size
    n = renderer.n
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    os.close(fd)
    cmd = [ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
           "-pix_fmt", "rgba", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
           "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
           "-f", "mp4", tmp]
    try:
        with tempfile.TemporaryFile() as err:
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                    stderr=err)
            try:
                try:
                    for i in range(n):
                        proc.stdin.write(renderer.frame(i)[0])
                        if progress is not None:
                            progress(i, n)
                    proc.stdin.close()
                except BrokenPipeError:       # ffmpeg quit early: report its message below
                    pass
                rc = proc.wait()
            except BaseException:
                proc.kill()
                proc.wait()
                raise
            if rc != 0:
                err.seek(0)
                msg = err.read().decode("utf-8", "replace").strip()[-2000:]
                raise InputError(f"ffmpeg failed with exit code {rc}: {msg or '(no output)'}",
                                 str(p))
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
