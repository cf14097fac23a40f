"""Text on video frames: a 5x7 bitmap font drawn with numpy, no font files.

:func:`draw_text` writes a line of text (digits, ``. - / : %`` and a few
lower-case letters) white on a darkened box into an RGB frame, in place;
drawing costs well under a millisecond a frame. :func:`caption` is the
video's time and speed line.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

# Each glyph: 7 rows of 5 columns, "#" set.
_GLYPHS: dict[str, tuple[str, ...]] = {
    "0": (" ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### "),
    "1": ("  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### "),
    "2": (" ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####"),
    "3": ("#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### "),
    "4": ("   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # "),
    "5": ("#####", "#    ", "#### ", "    #", "    #", "#   #", " ### "),
    "6": ("  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### "),
    "7": ("#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   "),
    "8": (" ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### "),
    "9": (" ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  "),
    " ": ("     ",) * 7,
    ".": ("     ", "     ", "     ", "     ", "     ", " ##  ", " ##  "),
    "-": ("     ", "     ", "     ", "#####", "     ", "     ", "     "),
    "/": ("     ", "    #", "   # ", "  #  ", " #   ", "#    ", "     "),
    ":": ("     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     "),
    "%": ("##   ", "##  #", "   # ", "  #  ", " #   ", "#  ##", "   ##"),
    "=": ("     ", "     ", "#####", "     ", "#####", "     ", "     "),
    "a": ("     ", "     ", " ### ", "    #", " ####", "#   #", " ####"),
    "e": ("     ", "     ", " ### ", "#   #", "#####", "#    ", " ### "),
    "k": ("#    ", "#    ", "#  # ", "# #  ", "##   ", "# #  ", "#  # "),
    "m": ("     ", "     ", "## # ", "# # #", "# # #", "# # #", "# # #"),
    "n": ("     ", "     ", "# ## ", "##  #", "#   #", "#   #", "#   #"),
    "o": ("     ", "     ", " ### ", "#   #", "#   #", "#   #", " ### "),
    "r": ("     ", "     ", "# ## ", "##  #", "#    ", "#    ", "#    "),
    "s": ("     ", "     ", " ####", "#    ", " ### ", "    #", "#### "),
    "t": (" #   ", " #   ", "#### ", " #   ", " #   ", " #  #", "  ## "),
    "v": ("     ", "     ", "#   #", "#   #", "#   #", " # # ", "  #  "),
    "x": ("     ", "     ", "#   #", " # # ", "  #  ", " # # ", "#   #"),
    "y": ("     ", "     ", "#   #", "#   #", " ####", "    #", " ### "),
}
GLYPH_W, GLYPH_H = 5, 7
CHARS = frozenset(_GLYPHS)
"""The characters the font draws; any other draws as a blank."""

_MASKS = {c: np.array([[ch == "#" for ch in row] for row in rows]) for c, rows in _GLYPHS.items()}


def text_mask(text: str, scale: int = 2) -> NDArray[np.bool_]:
    """Pixels of ``text`` (one line), ``(7*scale, 6*scale*len(text) - scale)`` bool."""
    if not text:
        return np.zeros((GLYPH_H * scale, 0), bool)
    gap = np.zeros((GLYPH_H, 1), bool)
    cols = []
    for i, c in enumerate(text):
        if i:
            cols.append(gap)
        cols.append(_MASKS.get(c, _MASKS[" "]))
    mask = np.concatenate(cols, axis=1)
    return np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)


def draw_text(frame: NDArray[np.uint8], text: str, x: int = 8, y: int = 8,
              scale: int = 2, pad: int | None = None, shade: float = 0.4) -> NDArray[np.uint8]:
    """Draw ``text`` into ``frame`` (``(h, w, 3)`` uint8, in place) at top-left ``(x, y)``.

    The box behind the text (``pad`` pixels around it, default ``scale*2``) is
    darkened to ``shade`` of its brightness; the text is white. Whatever does
    not fit in the frame is cut off. Returns ``frame``.
    """
    pad = 2 * scale if pad is None else pad
    mask = text_mask(text, scale)
    h, w = frame.shape[:2]
    y0, x0 = max(y - pad, 0), max(x - pad, 0)
    y1, x1 = min(y + mask.shape[0] + pad, h), min(x + mask.shape[1] + pad, w)
    if y1 <= y0 or x1 <= x0:
        return frame
    box = frame[y0:y1, x0:x1]
    box[:] = (box * shade).astype(np.uint8)
    my, mx = min(mask.shape[0], h - y), min(mask.shape[1], w - x)
    if my > 0 and mx > 0:
        frame[y:y + my, x:x + mx][mask[:my, :mx]] = 255
    return frame


def caption(t: float, v: float) -> str:
    """The overlay line: time [s] and speed [mm/s], e.g. ``t 3.20 s  v 295 mm/s``."""
    return f"t {t:5.2f} s  v {v:4.0f} mm/s"


def font_scale(height: int) -> int:
    """Glyph scale for a frame ``height`` px high: 1 below 360 px, 2 up to 600 px, ... 4."""
    return max(1, min(4, round(height / 240)))
