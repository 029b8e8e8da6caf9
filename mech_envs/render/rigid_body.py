"""Pictures of a rigid body from its state: the body, its principal axes, its angular momentum.

A free body is drawn as the uniform box that has its principal moments (side ``a_i`` along axis
``i`` with ``a_1² = 6 (I2 + I3 - I1) / M``, and cyclic), so a picture shows the real shape of the
inertia ellipsoid's body.  A top is drawn as a cone from its tip to a disc at its centre of mass.
"""

from __future__ import annotations

import numpy as np

from mech_envs import rotations
from mech_envs.render.canvas import Canvas, project, view_basis

AXIS_COLORS = ((214, 69, 65), (46, 160, 67), (52, 101, 164))  # body axes 1, 2, 3
FACE_COLORS = ((235, 160, 150), (160, 215, 160), (160, 185, 230))
MOMENTUM_COLOR = (30, 30, 30)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the 2-D convex hull, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        out: list = []
        for p in seq:
            while (
                len(out) >= 2
                and (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])
                <= 0
            ):
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _shade(color, light: float):
    return tuple(int(np.clip(c * (0.55 + 0.45 * light), 0, 255)) for c in color)


def box_half_sizes(inertia: np.ndarray) -> np.ndarray:
    """Half side lengths (unit mass) of the uniform box with these principal moments."""
    i1, i2, i3 = inertia
    sq = 6.0 * np.array([i2 + i3 - i1, i3 + i1 - i2, i1 + i2 - i3])
    return 0.5 * np.sqrt(np.maximum(sq, 0.0))


def draw_box_body(
    state: np.ndarray, inertia: np.ndarray, angular_momentum: np.ndarray, size: int = 400
) -> np.ndarray:
    """A free rigid body: shaded box, principal axes, and the angular momentum direction (black)."""
    half = box_half_sizes(inertia)
    half = np.maximum(half, 0.04 * half.max()) / half.max()  # largest half-side = 1
    canvas = Canvas(size, size, extent=2.4)
    q = state[:4]
    axes = rotations.to_matrix(q).T  # rows: body axes in the inertial frame
    view = view_basis()[2]
    for i in range(3):
        for sign in (-1.0, 1.0):
            normal = sign * axes[i]
            if normal @ view <= 0:  # back face
                continue
            j, k = (i + 1) % 3, (i + 2) % 3
            centre = normal * half[i]
            corners = np.array(
                [
                    centre + sj * half[j] * axes[j] + sk * half[k] * axes[k]
                    for sj, sk in ((1, 1), (1, -1), (-1, -1), (-1, 1))
                ]
            )
            xy, _ = project(corners)
            canvas.polygon(xy, _shade(FACE_COLORS[i], normal @ view))
            canvas.polyline(np.vstack([xy, xy[:1]]), (90, 90, 90), 1.5)
    for i in range(3):
        tip, _ = project(1.5 * max(half[i], 0.5) * axes[i])
        canvas.line(np.zeros(2), tip, AXIS_COLORS[i], 4)
    _draw_momentum(canvas, angular_momentum, 2.1)
    return canvas.image


def draw_top(
    state: np.ndarray,
    com_distance: float,
    radius: float,
    angular_momentum: np.ndarray,
    size: int = 400,
) -> np.ndarray:
    """A top on its tip: floor, shadow of the axis, cone and disc, spin mark, and L direction."""
    scale = 0.75 / max(abs(com_distance), radius)
    canvas = Canvas(size, size, extent=2.0)
    q = state[:4]
    e1, e2, e3 = rotations.to_matrix(q).T
    h, r = com_distance * scale, radius * scale
    ring = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    floor = np.stack(
        [1.6 * np.cos(ring), 1.6 * np.sin(ring), np.zeros_like(ring)], axis=-1
    ) - np.array([0, 0, 0.6])
    base = np.array(
        [0.0, 0.0, -0.6]
    )  # the tip rests on a table drawn 0.6 units below the view centre
    xy, _ = project(floor)
    canvas.polygon(xy, (225, 222, 212))
    shadow = base + np.array([e3[0], e3[1], 0.0]) * h
    canvas.line(project(base)[0], project(shadow)[0], (180, 176, 165), 5)
    disc = base + h * e3 + r * (np.cos(ring)[:, None] * e1 + np.sin(ring)[:, None] * e2)
    cone = np.vstack([disc, base])
    canvas.polygon(convex_hull(project(cone)[0]), _shade((200, 170, 110), 0.6))
    if e3 @ view_basis()[2] > 0:  # the upper face of the disc is visible
        canvas.polygon(project(disc)[0], _shade((230, 200, 130), 0.9))
    mark = project(np.array([base + h * e3, base + h * e3 + r * e1]))[0]
    canvas.line(mark[0], mark[1], AXIS_COLORS[0], 3)
    canvas.line(project(base + h * e3)[0], project(base + 1.6 * h * e3)[0], AXIS_COLORS[2], 4)
    _draw_momentum(canvas, angular_momentum, 1.6, origin=base)
    return canvas.image


def _draw_momentum(
    canvas: Canvas, angular_momentum: np.ndarray, length: float, origin=None
) -> None:
    origin = np.zeros(3) if origin is None else origin
    norm = np.linalg.norm(angular_momentum)
    if norm == 0:
        return
    end = origin + length * angular_momentum / norm
    a, b = project(np.array([origin, end]))[0]
    canvas.line(a, b, MOMENTUM_COLOR, 2)
    canvas.disc(b, 5, MOMENTUM_COLOR)
