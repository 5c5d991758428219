"""Unit quaternions (w, x, y, z), the orientation of rigid bodies: products, rotations, rotation matrices
and the free rotation of the integrator. The one place grainlab turns a quaternion into a rotation."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a ⊗ b of quaternions (w, x, y, z), broadcast over leading axes."""
    a0, a1, a2, a3 = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    b0, b1, b2, b3 = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0], axis=-1)


def rotation_matrices(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices [n, 3, 3] (body → world) of unit quaternions [n, 4] (w, x, y, z)."""
    w, x, y, z = quat.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


@njit(cache=True, inline="always")
def rotate(q0, q1, q2, q3, x, y, z, sign):
    """Rotate (x, y, z) by q (sign = 1: body → world) or by its conjugate (sign = −1: world → body)."""
    a, b, c = sign * q1, sign * q2, sign * q3
    tx = 2.0 * (b * z - c * y)
    ty = 2.0 * (c * x - a * z)
    tz = 2.0 * (a * y - b * x)
    return x + q0 * tx + b * tz - c * ty, y + q0 * ty + c * tx - a * tz, z + q0 * tz + a * ty - b * tx


SMALL_ANGLE = 1e-2  # below, cos and sin by their Taylor polynomials (first neglected term < 1e-20 relative)


@njit(cache=True, inline="always")
def cos_sin(angle):
    """(cos θ, sin θ): for |θ| < SMALL_ANGLE (a DEM step turns a grain by ~1e-5 rad) the Taylor polynomials
    to θ⁶ and θ⁷, whose first neglected terms θ⁸/8! and θ⁹/9! are below 1e-20 (relative): correct to
    rounding, at a fraction of the library calls' cost; else math.cos and math.sin."""
    if abs(angle) >= SMALL_ANGLE:
        return math.cos(angle), math.sin(angle)
    t2 = angle * angle
    return (1.0 - t2 * (0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0))),
            angle * (1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 * (1.0 / 5040.0)))))


@njit(cache=True, inline="always")
def spin(q0, q1, q2, q3, l0, l1, l2, axis, angle):
    """Free rotation about body axis ``axis`` by ``angle``: q ← q ⊗ (cos ½θ, sin ½θ e_axis), and the
    body-frame angular momentum turns the other way, L_b ← R_axis(−θ) L_b."""
    ch, sh = cos_sin(0.5 * angle)
    co, si = cos_sin(angle)
    if axis == 0:
        q0, q1, q2, q3 = ch * q0 - sh * q1, ch * q1 + sh * q0, ch * q2 + sh * q3, ch * q3 - sh * q2
        l1, l2 = co * l1 + si * l2, co * l2 - si * l1
    elif axis == 1:
        q0, q1, q2, q3 = ch * q0 - sh * q2, ch * q1 - sh * q3, ch * q2 + sh * q0, ch * q3 + sh * q1
        l0, l2 = co * l0 - si * l2, co * l2 + si * l0
    else:
        q0, q1, q2, q3 = ch * q0 - sh * q3, ch * q1 + sh * q2, ch * q2 - sh * q1, ch * q3 + sh * q0
        l0, l1 = co * l0 + si * l1, co * l1 - si * l0
    return q0, q1, q2, q3, l0, l1, l2


@njit(cache=True)
def matrix(quat, i):
    """Row-major rotation matrix of the (normalised) quaternion quat[i] = (w, x, y, z), body → world."""
    w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
    nn = w * w + x * x + y * y + z * z
    s = 2.0 / nn if nn > 0.0 else 0.0
    return (1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),
            s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x),
            s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y))
