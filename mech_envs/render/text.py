"""Text for the pictures: a 5×9 bitmap font drawn with numpy (no pillow, no system fonts).

Each glyph is 5 columns by 9 rows (capitals and digits on rows 0-6, descenders on rows 7-8), drawn
as ``#`` (ink) and ``.`` (paper) in the data file ``font_5x9.txt`` beside this module (package
data: an installed wheel carries it).  :func:`draw_text` scales it by whole pixels; a character
the font does not have is drawn as a hollow box, and :func:`missing_characters` lists them (the
tests hold every caption to the font).
"""

from __future__ import annotations

from importlib import resources

import numpy as np

GLYPH_WIDTH, GLYPH_HEIGHT = 5, 9
ADVANCE = GLYPH_WIDTH + 1  # one blank column between characters
LINE_HEIGHT = GLYPH_HEIGHT + 2
FONT_FILE = "font_5x9.txt"


def _parse(text: str) -> dict[str, np.ndarray]:
    """The glyphs of the font file: its note ends at the first blank line, then each glyph is its
    character's line and ``GLYPH_HEIGHT`` rows of ``GLYPH_WIDTH`` columns."""
    lines = text.partition("\n\n")[2].strip("\n").split("\n")
    glyphs: dict[str, np.ndarray] = {}
    step = GLYPH_HEIGHT + 1
    for start in range(0, len(lines), step):
        name, rows = lines[start], lines[start + 1 : start + step]
        if len(name) != 1 or len(rows) != GLYPH_HEIGHT or any(len(r) != GLYPH_WIDTH for r in rows):
            raise ValueError(f"malformed glyph {name!r} in the font")
        glyphs[name] = np.array([[c == "#" for c in row] for row in rows], dtype=bool)
    glyphs[" "] = np.zeros((GLYPH_HEIGHT, GLYPH_WIDTH), dtype=bool)
    return glyphs


GLYPHS = _parse(resources.files(__package__).joinpath(FONT_FILE).read_text(encoding="utf-8"))
_MISSING = np.zeros((GLYPH_HEIGHT, GLYPH_WIDTH), dtype=bool)
_MISSING[[0, 6], :] = True
_MISSING[:7, [0, -1]] = True


def missing_characters(text: str) -> set[str]:
    """The characters of ``text`` that the font does not draw."""
    return {c for c in text if c not in GLYPHS}


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of one line of text."""
    return max(len(text) * ADVANCE - 1, 0) * scale, GLYPH_HEIGHT * scale


def draw_text(image: np.ndarray, column: int, row: int, text: str, color, scale: int = 1) -> None:
    """Draw one line of ``text`` into ``image`` (H, W, 3) with its top-left corner at (column, row)."""
    height, width = image.shape[:2]
    for k, char in enumerate(text):
        mask = GLYPHS.get(char, _MISSING)
        if scale > 1:
            mask = np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)
        c0, r0 = column + k * ADVANCE * scale, row
        c1, r1 = min(c0 + mask.shape[1], width), min(r0 + mask.shape[0], height)
        if c0 >= width or r0 >= height or c1 <= 0 or r1 <= 0:
            continue
        mc0, mr0 = max(-c0, 0), max(-r0, 0)
        region = image[max(r0, 0) : r1, max(c0, 0) : c1]
        region[mask[mr0 : mr0 + region.shape[0], mc0 : mc0 + region.shape[1]]] = color


def draw_caption(image: np.ndarray, lines: list[str], scale: int = 1, corner: str = "top") -> None:
    """Lines of text on a pale band across the top (or ``corner="bottom"``) of the picture."""
    if not lines:
        return
    pad = 3 * scale
    band = len(lines) * LINE_HEIGHT * scale + pad
    height = image.shape[0]
    r0 = 0 if corner == "top" else height - band
    region = image[r0 : r0 + band]
    region[:] = (0.25 * region + 0.75 * 255).astype(np.uint8)  # fade what lies under the text
    for i, line in enumerate(lines):
        draw_text(image, pad, r0 + pad + i * LINE_HEIGHT * scale, line, (25, 25, 25), scale)


def draw_legend(image: np.ndarray, entries: list[tuple[tuple[int, int, int], str]]) -> None:
    """A key in the bottom-left corner: a short coloured bar and its label per entry."""
    if not entries:
        return
    height = image.shape[0]
    width = max(text_size(label)[0] for _, label in entries) + 22
    band = len(entries) * LINE_HEIGHT + 4
    region = image[height - band : height, :width]
    region[:] = (0.25 * region + 0.75 * 255).astype(np.uint8)
    for i, (color, label) in enumerate(entries):
        row = height - band + 3 + i * LINE_HEIGHT
        image[row + 3 : row + 6, 3:15] = color
        draw_text(image, 19, row, label, (25, 25, 25))
