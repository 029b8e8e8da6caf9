"""Compiled fast paths of :class:`~mech_envs.systems.gravitation.TwoBody` and ``NBody`` (numba, cached on disk).

The same equations as ``TwoBody.derivative`` and ``NBody.derivative``, RK4 as
:func:`mech_envs.integrators.rk4_step`; tests/test_fast.py holds both kernels to the numpy reference
at 1e-12::

    TwoBody:  r' = v,   v' = -γ r / |r|³ + a
    NBody:    r_i' = v_i,   v_i' = Σ_{j≠i} G m_j (r_j - r_i) / |r_j - r_i|³   (+ a on body N)

Layout as in :mod:`mech_envs.systems.rigid_body_fast`: the batch as components x rows, the innermost
loop over rows and free of branches, so LLVM vectorises it across rows.  The gravitation tasks'
compiled driver calls :func:`two_body_columns` and :func:`three_body_columns` on its columns; the
geometry they read from the states (conics, the synodic frame) is written once as formulas in
:mod:`mech_envs.systems.gravitation_formulas`, which the driver inlines.  ``1 / (d² sqrt(d²))``
stands for numpy's ``d² ** -1.5`` because ``sqrt`` vectorises and ``pow`` does not (they differ in
the last bit).

TwoBody keeps a whole RK4 step of its six components in registers.  NBody works on blocks of
``BLOCK`` rows with scratch arrays per RK4 stage: the pair loop (``i < j``, each pair's ``1/d³``
computed once and used for both bodies, Newton's third law) runs outside the row loop, so one kernel
serves any N and the row loop stays vectorisable; a block of 18 x 128 doubles per array stays in
the L1/L2 cache.
"""

from __future__ import annotations

import math

import numpy as np

from mech_envs.fast import inline, njit
from mech_envs.formula import formula
from mech_envs.integrators import inlined_rk4_step


# ----- TwoBody -------------------------------------------------------------------------------
@formula  # the tasks' rates formula calls it on numpy columns; the kernel inlines it (below)
def kepler_acceleration(x, y, z, ux, uy, uz, gamma):
    """``-γ r / |r|³ + u`` with rr = (x² + y²) + z²: the two-body equations, once (``TwoBody.derivative``
    calls it on numpy arrays).  One division ``γ / |r|³``, not three ``(-γ x) / |r|³``: the divisions
    bound the kernel's rate."""
    rr = (x * x + y * y) + z * z
    q = -gamma / (rr * np.sqrt(rr))
    return q * x + ux, q * y + uy, q * z + uz


_kepler_acceleration = inline(kepler_acceleration)  # the kernel's handle


@inline
def _kepler_rates(y, a):
    """``(v, -γ r / |r|³ + u)`` of the state tuple ``y`` with the row's thrust and γ ``a``."""
    acceleration = _kepler_acceleration(y[0], y[1], y[2], a[0], a[1], a[2], a[3])
    return (y[3], y[4], y[5], acceleration[0], acceleration[1], acceleration[2])


@njit
def two_body_columns(s, u, gamma, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``s`` (6, B) in place, controls ``u`` (3, B),
    ``gamma`` per row (B,)."""
    h = dt / substeps
    X, Y, Z, VX, VY, VZ = s[0], s[1], s[2], s[3], s[4], s[5]
    UX, UY, UZ = u[0], u[1], u[2]
    for _ in range(substeps):
        for r in range(s.shape[1]):
            y = (X[r], Y[r], Z[r], VX[r], VY[r], VZ[r])
            row = (UX[r], UY[r], UZ[r], gamma[r])
            X[r], Y[r], Z[r], VX[r], VY[r], VZ[r] = inlined_rk4_step(_kepler_rates, y, row, h)
    return s


def integrate_two_body(
    rows: np.ndarray, controls: np.ndarray, gamma: float, dt: float, substeps: int
) -> np.ndarray:
    """RK4 of the rows (B, 6) under controls (B, 3), one γ for all rows: a new (B, 6) array."""
    columns = np.array(rows.T, order="C")  # always a copy: the kernel works in place
    gammas = np.full(rows.shape[0], float(gamma))
    two_body_columns(columns, np.ascontiguousarray(controls.T), gammas, dt, substeps)
    return np.ascontiguousarray(columns.T)


# ----- NBody, three bodies: a whole RK4 step in registers -------------------------------------
@formula  # the tasks' rates formula calls it on numpy columns; the kernels inline it (below)
def three_body_acceleration(p, ux, uy, uz, gm0, gm1, gm2):
    """The nine accelerations of positions ``p`` (a 9-tuple), thrust ``u`` on body 3; each pair's
    ``1/d³`` once, ``a_i = Σ_j G m_j (r_j - r_i) / d³`` summed over ascending j as the reference."""
    dx01, dy01, dz01 = p[3] - p[0], p[4] - p[1], p[5] - p[2]
    dx02, dy02, dz02 = p[6] - p[0], p[7] - p[1], p[8] - p[2]
    dx12, dy12, dz12 = p[6] - p[3], p[7] - p[4], p[8] - p[5]
    d2 = (dx01 * dx01 + dy01 * dy01) + dz01 * dz01
    i01 = 1.0 / (d2 * np.sqrt(d2))
    d2 = (dx02 * dx02 + dy02 * dy02) + dz02 * dz02
    i02 = 1.0 / (d2 * np.sqrt(d2))
    d2 = (dx12 * dx12 + dy12 * dy12) + dz12 * dz12
    i12 = 1.0 / (d2 * np.sqrt(d2))
    f01, f02, f10, f12, f20, f21 = i01 * gm1, i02 * gm2, i01 * gm0, i12 * gm2, i02 * gm0, i12 * gm1
    return (
        f01 * dx01 + f02 * dx02,
        f01 * dy01 + f02 * dy02,
        f01 * dz01 + f02 * dz02,
        -(f10 * dx01) + f12 * dx12,
        -(f10 * dy01) + f12 * dy12,
        -(f10 * dz01) + f12 * dz12,
        (-(f20 * dx02) - f21 * dx12) + ux,
        (-(f20 * dy02) - f21 * dy12) + uy,
        (-(f20 * dz02) - f21 * dz12) + uz,
    )


_three_body_acceleration = inline(three_body_acceleration)  # the kernels' handle


@inline
def _three_body_rates(y, a):
    """``(v, a(r))`` of the 18-tuple ``y`` (the nine positions, then the nine velocities) with the row's
    thrust on body 3 and masses G m ``a``."""
    acceleration = _three_body_acceleration(y[:9], a[0], a[1], a[2], a[3], a[4], a[5])
    return y[9:] + acceleration


LANES = 8  # rows per packed block of the three-body kernel
#: the components of a row in a packed block: the 18 of the state, the 3 of the thrust, the 3 masses
#: (G m, per row: each row its own bodies)
_PACKED = 24
# offsets into a packed block as unsigned integers: numba then emits no negative-index wraparound,
# whose selects made the addresses non-consecutive and kept LLVM from vectorising (1.0 vs 4.8 M rows/s)
_L = np.uint64(LANES)
_VELOCITY = np.uint64(9 * LANES)
_THRUST = np.uint64(18 * LANES)
_MASSES = np.uint64(21 * LANES)
_BLOCK = np.uint64(_PACKED * LANES)


@inline
def _offsets9(i):
    """``i, i + L, ..., i + 8 L``: where the nine components of one row of a packed block lie."""
    i1 = i + _L
    i2 = i1 + _L
    i3 = i2 + _L
    i4 = i3 + _L
    i5 = i4 + _L
    i6 = i5 + _L
    i7 = i6 + _L
    return i, i1, i2, i3, i4, i5, i6, i7, i7 + _L


@inline
def _load9(x, i):
    """Nine components of one row of a packed block."""
    o = _offsets9(i)
    return (x[o[0]], x[o[1]], x[o[2]], x[o[3]], x[o[4]], x[o[5]], x[o[6]], x[o[7]], x[o[8]])


@inline
def _store9(x, i, values):
    """The inverse of :func:`_load9`."""
    o = _offsets9(i)
    x[o[0]], x[o[1]], x[o[2]], x[o[3]], x[o[4]], x[o[5]], x[o[6]], x[o[7]], x[o[8]] = values


@njit
def three_body_blocks(x, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` in place of the packed blocks of ``x``, thrust on body 3.

    ``x`` is flat: block after block of 24 x :data:`LANES` (the 18 state components, then the 3
    thrust components, then the 3 masses G m, each over the block's rows).  Why packed: with the state as 18 separate row
    arrays LLVM does not vectorise the row loop ("too many memory checks needed": it cannot prove 21
    arrays apart); in one flat array at offsets it can compute, it needs no checks.
    """
    h = dt / substeps
    for q in range(np.uint64(x.size) // _BLOCK):
        base = np.uint64(q) * _BLOCK
        for _ in range(substeps):  # a block stays in L1 over the substeps
            for lane in range(_L):  # the vectorised loop
                r = base + np.uint64(lane)
                p, v = _load9(x, r), _load9(x, r + _VELOCITY)
                t = r + _THRUST
                ux, uy, uz = x[t], x[t + _L], x[t + _L + _L]
                k = r + _MASSES
                gm0, gm1, gm2 = x[k], x[k + _L], x[k + _L + _L]
                # the whole RK4 step in registers: a loop over the components here would be the
                # innermost loop, and LLVM vectorises only that one
                y = inlined_rk4_step(_three_body_rates, p + v, (ux, uy, uz, gm0, gm1, gm2), h)
                _store9(x, r, y[:9])
                _store9(x, r + _VELOCITY, y[9:])
    return x


@njit
def _pack(rows, controls, gm0, gm1, gm2):
    """Rows (B, 18), thrusts (B, 3) and masses (B,) each as packed blocks (see
    :func:`three_body_blocks`); the last block is padded with copies of the last row, so every lane
    integrates a real state."""
    count = rows.shape[0]
    blocks = (count + LANES - 1) // LANES
    x = np.empty(blocks * _PACKED * LANES)
    for b in range(blocks):
        for lane in range(LANES):
            row = min(b * LANES + lane, count - 1)
            base = b * _PACKED * LANES + lane
            for c in range(18):
                x[base + c * LANES] = rows[row, c]
            for c in range(3):
                x[base + (18 + c) * LANES] = controls[row, c]
            x[base + 21 * LANES] = gm0[row]
            x[base + 22 * LANES] = gm1[row]
            x[base + 23 * LANES] = gm2[row]
    return x


@njit
def _unpack(x, count):
    """The states (count, 18) of packed blocks."""
    out = np.empty((count, 18))
    for row in range(count):
        base = (row // LANES) * _PACKED * LANES + row % LANES
        for c in range(18):
            out[row, c] = x[base + c * LANES]
    return out


@njit
def _unpack_into(x, rows):
    """The states of packed blocks into ``rows`` (B, 18) (any layout: a transposed view of columns, say)."""
    for row in range(rows.shape[0]):
        base = (row // LANES) * _PACKED * LANES + row % LANES
        for c in range(18):
            rows[row, c] = x[base + c * LANES]
    return rows


@njit
def three_body_rows(rows, controls, gm0, gm1, gm2, dt, substeps):
    """:func:`three_body_blocks`' RK4, the same operations, row by row in place on ``rows`` (B, 18),
    masses per row: for fewer rows than a block (a single env), which would pad a block to
    :data:`LANES` rows."""
    h = dt / substeps
    for r in range(rows.shape[0]):
        p = (
            rows[r, 0],
            rows[r, 1],
            rows[r, 2],
            rows[r, 3],
            rows[r, 4],
            rows[r, 5],
            rows[r, 6],
            rows[r, 7],
            rows[r, 8],
        )
        v = (
            rows[r, 9],
            rows[r, 10],
            rows[r, 11],
            rows[r, 12],
            rows[r, 13],
            rows[r, 14],
            rows[r, 15],
            rows[r, 16],
            rows[r, 17],
        )
        ux, uy, uz = controls[r, 0], controls[r, 1], controls[r, 2]
        m0, m1, m2 = gm0[r], gm1[r], gm2[r]
        y = p + v
        for _ in range(substeps):
            y = inlined_rk4_step(_three_body_rates, y, (ux, uy, uz, m0, m1, m2), h)
        p, v = y[:9], y[9:]
        for c in range(9):
            rows[r, c], rows[r, 9 + c] = p[c], v[c]
    return rows


@njit
def three_body_columns(s, u, gm0, gm1, gm2, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``s`` (18, B) in place, thrust ``u`` (3, B) on
    body 3, masses ``gm0, gm1, gm2`` per row (B,): :func:`three_body_blocks` on packed copies,
    :func:`three_body_rows` for fewer rows than a block (the operations of
    :func:`integrate_three_body`, so the same bits)."""
    if s.shape[1] < LANES:
        three_body_rows(s.T, u.T, gm0, gm1, gm2, dt, substeps)
    else:
        x = _pack(s.T, u.T, gm0, gm1, gm2)
        three_body_blocks(x, dt, substeps)
        _unpack_into(x, s.T)
    return s


def integrate_three_body(
    rows: np.ndarray, controls: np.ndarray, gm: np.ndarray, dt: float, substeps: int
) -> np.ndarray:
    """RK4 of the rows (B, 18) under the thrust (B, 3) on body 3, one set of masses ``gm`` for all
    rows, through :func:`three_body_blocks` (:func:`three_body_rows` for fewer rows than a block)."""
    each = np.ones(rows.shape[0])
    masses = gm[0] * each, gm[1] * each, gm[2] * each
    if rows.shape[0] < LANES:
        return three_body_rows(
            np.array(rows, dtype=np.float64),
            np.ascontiguousarray(controls, dtype=np.float64),
            *masses,
            dt,
            substeps,
        )
    x = _pack(rows, controls, *masses)
    three_body_blocks(x, dt, substeps)
    return _unpack(x, rows.shape[0])


# ----- NBody, any N: blocks of rows, the pair loop outside the row loop ------------------------
BLOCK = 128


@njit
def _nbody_derivative(y, u, gm, out, m):
    """``out[:, :m] = (v, a)`` of the block ``y[:, :m]`` (6N, ·), thrust ``u[:, :m]`` on body N."""
    n3 = y.shape[0] // 2
    nb = n3 // 3
    for c in range(n3):  # r' = v
        yc, oc = y[n3 + c], out[c]
        for r in range(m):
            oc[r] = yc[r]
    for c in range(n3, 2 * n3):
        oc = out[c]
        for r in range(m):
            oc[r] = 0.0
    for i in range(nb):
        xi, yi, zi = y[3 * i], y[3 * i + 1], y[3 * i + 2]
        axi, ayi, azi = out[n3 + 3 * i], out[n3 + 3 * i + 1], out[n3 + 3 * i + 2]
        gmi = gm[i]
        for j in range(i + 1, nb):
            xj, yj, zj = y[3 * j], y[3 * j + 1], y[3 * j + 2]
            axj, ayj, azj = out[n3 + 3 * j], out[n3 + 3 * j + 1], out[n3 + 3 * j + 2]
            gmj = gm[j]
            for r in range(m):
                dx, dy, dz = xj[r] - xi[r], yj[r] - yi[r], zj[r] - zi[r]  # r_j - r_i
                d2 = (dx * dx + dy * dy) + dz * dz
                inv3 = 1.0 / (d2 * math.sqrt(d2))
                fi, fj = inv3 * gmj, inv3 * gmi
                axi[r] += fi * dx
                ayi[r] += fi * dy
                azi[r] += fi * dz
                axj[r] -= fj * dx
                ayj[r] -= fj * dy
                azj[r] -= fj * dz
    last = 2 * n3 - 3
    for c in range(3):
        oc, uc = out[last + c], u[c]
        for r in range(m):
            oc[r] += uc[r]


@njit
def _stage(y, x, k, factor, m):
    """``y[:, :m] = x[:, :m] + factor * k[:, :m]``."""
    for c in range(x.shape[0]):
        yc, xc, kc = y[c], x[c], k[c]
        for r in range(m):
            yc[r] = xc[r] + factor * kc[r]


@njit
def nbody_columns(s, u, gm, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``s`` (6N, B) in place, thrust ``u`` (3, B)
    on body N, in blocks of :data:`BLOCK` rows."""
    h = dt / substeps
    g = 0.5 * h
    w = h / 6.0
    n = s.shape[0]
    x = np.empty((n, BLOCK))
    ub = np.empty((3, BLOCK))
    y = np.empty((n, BLOCK))
    k1 = np.empty((n, BLOCK))
    k23 = np.empty((n, BLOCK))
    k = np.empty((n, BLOCK))
    for start in range(0, s.shape[1], BLOCK):
        m = min(BLOCK, s.shape[1] - start)
        for c in range(n):
            for r in range(m):
                x[c, r] = s[c, start + r]
        for c in range(3):
            for r in range(m):
                ub[c, r] = u[c, start + r]
        for _ in range(substeps):
            _nbody_derivative(x, ub, gm, k1, m)
            _stage(y, x, k1, g, m)
            _nbody_derivative(y, ub, gm, k23, m)
            _stage(y, x, k23, g, m)
            _nbody_derivative(y, ub, gm, k, m)
            for c in range(n):  # k2 + k3, summed first as in rk4_step
                kc, k23c = k[c], k23[c]
                for r in range(m):
                    k23c[r] += kc[r]
            _stage(y, x, k, h, m)
            _nbody_derivative(y, ub, gm, k, m)
            for c in range(n):  # x + h/6 (k1 + 2 (k2 + k3) + k4)
                xc, k1c, k23c, kc = x[c], k1[c], k23[c], k[c]
                for r in range(m):
                    xc[r] = xc[r] + w * ((k1c[r] + 2.0 * k23c[r]) + kc[r])
        for c in range(n):
            for r in range(m):
                s[c, start + r] = x[c, r]
    return s


def integrate_nbody(
    rows: np.ndarray, controls: np.ndarray, gm: np.ndarray, dt: float, substeps: int
) -> np.ndarray:
    """RK4 of the rows (B, 6N) under the thrust (B, 3) on body N: a new (B, 6N) array."""
    if gm.size == 3:
        return integrate_three_body(rows, controls, gm, dt, substeps)
    columns = np.array(rows.T, order="C")  # always a copy: the kernel works in place
    nbody_columns(columns, np.ascontiguousarray(controls.T), gm, dt, substeps)
    return np.ascontiguousarray(columns.T)
