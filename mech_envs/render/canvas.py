"""A tiny numpy rasteriser: pictures drawn from a state alone, no window system needed.

Everything the envs draw is made of convex polygons (faces, thick line segments, discs as
many-sided polygons), filled back to front.  ``rgb_array`` frames therefore need only numpy;
pygame is needed only to show them in a window (:class:`Window`).
"""

from __future__ import annotations

import numpy as np

Color = tuple[int, int, int]


class Canvas:
    """An ``(height, width, 3) uint8`` image with y pointing up and an affine world-to-pixel map."""

    def __init__(
        self,
        width: int = 400,
        height: int = 400,
        extent: float = 1.0,
        background: Color = (250, 250, 247),
    ):
        self.width, self.height = int(width), int(height)
        self.scale = 0.5 * min(self.width, self.height) / extent  # pixels per world unit
        self.image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self.image[:] = background
        self._cols = np.arange(self.width) + 0.5
        self._rows = np.arange(self.height) + 0.5

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y), origin at the centre, y up -> pixel (column, row)."""
        xy = np.asarray(xy, dtype=float)
        return np.stack(
            [
                0.5 * self.width + self.scale * xy[..., 0],
                0.5 * self.height - self.scale * xy[..., 1],
            ],
            axis=-1,
        )

    def polygon(self, xy: np.ndarray, color: Color) -> None:
        """Fill a convex polygon given by world vertices (k, 2) in either winding order."""
        self._fill_convex(self.to_pixels(xy), color)

    def line(self, a, b, color: Color, width: float = 2.0) -> None:
        """A segment of ``width`` pixels between world points ``a`` and ``b``."""
        pa, pb = self.to_pixels(a), self.to_pixels(b)
        d = pb - pa
        length = float(np.hypot(*d))
        if length < 1e-9:
            return self._fill_convex(self._disc_vertices(pa, 0.5 * width), color)
        n = np.array([-d[1], d[0]]) / length * (0.5 * width)
        self._fill_convex(np.array([pa + n, pb + n, pb - n, pa - n]), color)

    def polyline(self, xy: np.ndarray, color: Color, width: float = 1.5) -> None:
        for a, b in zip(xy[:-1], xy[1:]):
            self.line(a, b, color, width)

    def disc(self, centre, radius_px: float, color: Color) -> None:
        """A filled circle of ``radius_px`` pixels around a world point."""
        self._fill_convex(self._disc_vertices(self.to_pixels(centre), radius_px), color)

    @staticmethod
    def _disc_vertices(c: np.ndarray, r: float, sides: int = 24) -> np.ndarray:
        a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
        return c + r * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def _fill_convex(self, p: np.ndarray, color: Color) -> None:
        c0, r0 = np.floor(p.min(axis=0)).astype(int)
        c1, r1 = np.ceil(p.max(axis=0)).astype(int)
        c0, r0 = max(c0, 0), max(r0, 0)
        c1, r1 = min(c1, self.width), min(r1, self.height)
        if c0 >= c1 or r0 >= r1:
            return
        x = self._cols[c0:c1][None, :]
        y = self._rows[r0:r1][:, None]
        # inside = same side of every edge; the sign of the area fixes the winding order
        e = np.roll(p, -1, axis=0) - p
        area = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        sign = 1.0 if area >= 0 else -1.0
        inside = np.ones((r1 - r0, c1 - c0), dtype=bool)
        for (px, py), (ex, ey) in zip(p, e):
            inside &= sign * (ex * (y - py) - ey * (x - px)) >= 0.0
        self.image[r0:r1, c0:c1][inside] = color


AZIMUTH, ELEVATION = np.radians(35.0), np.radians(20.0)  # the default camera


def view_basis(azimuth: float = AZIMUTH, elevation: float = ELEVATION) -> np.ndarray:
    """Rows: the screen's right and up directions and the direction toward the viewer (z up)."""
    ca, sa, ce, se = np.cos(azimuth), np.sin(azimuth), np.cos(elevation), np.sin(elevation)
    return np.array([[-sa, ca, 0.0], [-se * ca, -se * sa, ce], [ce * ca, ce * sa, se]])


def project(
    points: np.ndarray, azimuth: float = AZIMUTH, elevation: float = ELEVATION
) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic view of inertial points (..., 3): screen (x, y) and depth (larger = nearer)."""
    right, up, toward_viewer = view_basis(azimuth, elevation)
    return np.stack([points @ right, points @ up], axis=-1), points @ toward_viewer


class Window:
    """A pygame window that shows rgb frames; pygame is imported only when one is opened."""

    def __init__(self, title: str, width: int, height: int, fps: float):
        try:
            import pygame
        except ImportError as err:  # pragma: no cover - depends on the installation
            raise ImportError(
                'render_mode="human" needs pygame: pip install "mech_envs[render]"'
            ) from err
        self._pygame = pygame
        pygame.display.init()  # the display only: no audio device is needed (or opened)
        pygame.display.set_caption(title)
        self._screen = pygame.display.set_mode((width, height))
        self._clock = pygame.time.Clock()
        self._fps = fps

    def show(self, frame: np.ndarray) -> None:
        pg = self._pygame
        pg.event.pump()
        pg.surfarray.blit_array(self._screen, np.ascontiguousarray(frame.swapaxes(0, 1)))
        pg.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        self._pygame.display.quit()
        self._pygame.quit()
