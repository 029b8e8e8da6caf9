"""Pictures of a rigid body from its state: the body, its principal axes, its angular momentum.

A free body is drawn as the uniform box that has its principal moments (side ``a_i`` along axis
``i`` with ``a_1² = 6 (I2 + I3 - I1) / M``, and cyclic), so a picture shows the real shape of the
inertia ellipsoid's body.  A top is drawn as a cone from its tip to a disc at its centre of mass.
"""

from __future__ import annotations

import numpy as np

from mech_envs import rotations
from mech_envs.render.canvas import AZIMUTH, Canvas, cone_outline, convex_hull, project, view_basis
from mech_envs.render.text import draw_legend

AXIS_COLORS = ((214, 69, 65), (46, 160, 67), (52, 101, 164))  # body axes 1, 2, 3
FACE_COLORS = ((235, 160, 150), (160, 215, 160), (160, 185, 230))
MOMENTUM_COLOR = (30, 30, 30)
RATE_COLOR = (235, 130, 20)  # the angular velocity
TARGET_COLOR = (170, 60, 170)  # what the task asks for
TOP_ELEVATION = np.radians(12.0)  # the top's camera: low, to show the tilt against the floor


def _shade(color, light: float):
    return tuple(int(np.clip(c * (0.55 + 0.45 * light), 0, 255)) for c in color)


def box_half_sizes(inertia: np.ndarray) -> np.ndarray:
    """Half side lengths (unit mass) of the uniform box with these principal moments."""
    i1, i2, i3 = inertia
    sq = 6.0 * np.array([i2 + i3 - i1, i3 + i1 - i2, i1 + i2 - i3])
    return 0.5 * np.sqrt(np.maximum(sq, 0.0))


def draw_box_body(
    state: np.ndarray,
    inertia: np.ndarray,
    angular_momentum: np.ndarray,
    target_axis: int | None = None,
    cone_angle: float | None = None,
    size: int = 400,
    target_sign: float = 1.0,
    target_attitude: np.ndarray | None = None,
) -> np.ndarray:
    """A free rigid body: shaded box, principal axes (1 red, 2 green, 3 blue), the angular momentum
    direction (black, fixed in space), the angular velocity w (orange), and — for a task that holds
    w near a body axis — that target axis' cone of half-angle ``cone_angle`` (dashed outline; about
    the axis' negative end for ``target_sign < 0``, a flipped spin) — or, for a task that turns the
    body to an attitude, the axes that attitude ``target_attitude`` (a quaternion) puts the body's at
    (dashed, in the body axes' colours); a legend in the bottom-left corner names the lines."""
    half = box_half_sizes(inertia)
    half = np.maximum(half, 0.04 * half.max()) / half.max()  # largest half-side = 1
    canvas = Canvas(size, size, extent=2.4)
    q = state[:4]
    rotation = rotations.to_matrix(q)
    axes = rotation.T  # rows: body axes in the inertial frame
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
    legend = [(MOMENTUM_COLOR, "L  angular momentum (fixed in space)")]
    if target_axis is not None and cone_angle is not None:
        outline, rim = cone_outline(np.sign(target_sign) * axes[target_axis], cone_angle, 2.0)
        canvas.dashed(outline, TARGET_COLOR, 2.0)
        canvas.dashed(np.vstack([rim, rim[:1]]), TARGET_COLOR, 1.5)
        legend.append(
            (
                TARGET_COLOR,
                f"target: w within {np.degrees(cone_angle):.3g}° of axis "
                f"{'-' if target_sign < 0 else ''}{target_axis + 1}",
            )
        )
    if target_attitude is not None:
        goal = rotations.to_matrix(np.asarray(target_attitude, dtype=float)).T
        for i in range(3):
            tip, _ = project(1.5 * max(half[i], 0.5) * goal[i])
            canvas.dashed(np.vstack([np.zeros(2), tip]), AXIS_COLORS[i], 2.0)
        legend.append((TARGET_COLOR, "target: the body axes there (dashed)"))
    w = rotation @ state[4:7]
    if np.linalg.norm(w) > 0:
        tip = project(2.0 * w / np.linalg.norm(w))[0]
        canvas.line(np.zeros(2), tip, RATE_COLOR, 3)
        canvas.disc(tip, 5, RATE_COLOR)
    legend.append((RATE_COLOR, "w  angular velocity"))
    _draw_momentum(canvas, angular_momentum, 2.1)
    legend.append((AXIS_COLORS[1], "body axes 1 red, 2 green, 3 blue"))
    draw_legend(canvas.image, legend)
    return canvas.image


def top_camera(axis: np.ndarray) -> dict[str, float]:
    """The top's camera for its symmetry axis (inertial): it looks at right angles to the plane of
    the axis and the vertical, so the axis' inclination is seen in full (an upright axis: the
    default azimuth)."""
    horizontal = float(np.hypot(axis[0], axis[1]))
    azimuth = float(np.arctan2(axis[1], axis[0])) - 0.5 * np.pi if horizontal > 1e-9 else AZIMUTH
    return {"azimuth": azimuth, "elevation": float(TOP_ELEVATION)}


def draw_top(
    state: np.ndarray,
    com_distance: float,
    radius: float,
    angular_momentum: np.ndarray,
    target_inclination: float | None = None,
    size: int = 400,
) -> np.ndarray:
    """A top on its tip: floor with fixed compass ticks, shadow of the axis, cone and disc, spin
    mark, L direction, and the target inclination's cone about the vertical (dashed).

    The camera looks at right angles to the plane of the axis and the vertical (it turns with the
    precession, which the floor's fixed ticks then show), so the picture always shows the true tilt.
    """
    scale = 0.75 / max(abs(com_distance), radius)
    canvas = Canvas(size, size, extent=2.0)
    q = state[:4]
    e1, e2, e3 = rotations.to_matrix(q).T
    view = top_camera(e3)

    def seen(points):
        return project(np.asarray(points, dtype=float), **view)[0]

    h, r = com_distance * scale, radius * scale
    ring = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    base = np.array(
        [0.0, 0.0, -0.6]
    )  # the tip rests on a table drawn 0.6 units below the view centre
    floor = base + np.stack([1.6 * np.cos(ring), 1.6 * np.sin(ring), np.zeros_like(ring)], axis=-1)
    canvas.polygon(seen(floor), (225, 222, 212))
    for angle in np.arange(
        0.0, 2 * np.pi, 0.5 * np.pi
    ):  # fixed marks: they turn as the camera does
        direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        canvas.line(seen(base + 1.35 * direction), seen(base + 1.6 * direction), (150, 146, 135), 3)
    shadow = base + np.array([e3[0], e3[1], 0.0]) * h
    canvas.line(seen(base), seen(shadow), (180, 176, 165), 5)
    legend = []
    if target_inclination is not None:
        outline, rim = cone_outline(
            np.array([0.0, 0.0, 1.0]), target_inclination, 1.6 * h, origin=base, **view
        )
        canvas.dashed(outline, TARGET_COLOR, 2.0)
        canvas.dashed(np.vstack([rim, rim[:1]]), TARGET_COLOR, 1.5)
        legend.append(
            (TARGET_COLOR, f"target inclination {np.degrees(target_inclination):.3g}° (cone)")
        )
    disc = base + h * e3 + r * (np.cos(ring)[:, None] * e1 + np.sin(ring)[:, None] * e2)
    cone = np.vstack([disc, base])
    canvas.polygon(convex_hull(seen(cone)), _shade((200, 170, 110), 0.6))
    if e3 @ view_basis(**view)[2] > 0:  # the upper face of the disc is visible
        canvas.polygon(seen(disc), _shade((230, 200, 130), 0.9))
    mark = seen(np.array([base + h * e3, base + h * e3 + r * e1]))
    canvas.line(mark[0], mark[1], AXIS_COLORS[0], 3)
    canvas.line(seen(base + h * e3), seen(base + 1.6 * h * e3), AXIS_COLORS[2], 4)
    legend.append((AXIS_COLORS[2], "symmetry axis"))
    _draw_momentum(canvas, angular_momentum, 1.6, origin=base, **view)
    legend.append((MOMENTUM_COLOR, "L  angular momentum"))
    draw_legend(canvas.image, legend)
    return canvas.image


def _draw_momentum(
    canvas: Canvas, angular_momentum: np.ndarray, length: float, origin=None, **view
) -> None:
    origin = np.zeros(3) if origin is None else origin
    norm = np.linalg.norm(angular_momentum)
    if norm == 0:
        return
    end = origin + length * angular_momentum / norm
    a, b = project(np.array([origin, end]), **view)[0]
    canvas.line(a, b, MOMENTUM_COLOR, 2)
    canvas.disc(b, 5, MOMENTUM_COLOR)
