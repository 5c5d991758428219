"""Leapfrog (velocity-Verlet equivalent) integration with local non-viscous damping, and time steps.

One kernel per step, in parallel over bodies: gather each body's contact forces in the fixed adjacency
order (deterministic, no atomics), add gravity, apply Cundall's local damping (PFC's default), then

    v(t+dt/2) = v(t−dt/2) + dt·(F + F_d)/(s·m),   x(t+dt) = x(t) + dt·v(t+dt/2),
    F_d,k = −α·|F_k|·sign(v_k)  (per component; the same for torques and ω),

with ``s`` the density-scaling factor of the body (inertia only: gravity uses the true mass). Spheres
turn with ω += dt·(T + T_d)/(s·I); the quaternion follows dq/dt = ½ (0, ω) ⊗ q, renormalised.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .law import pair_stiffness, wall_stiffness


@njit(cache=True)
def _damped(force, v, alpha):
    if v > 0.0:
        return force - alpha * abs(force)
    if v < 0.0:
        return force + alpha * abs(force)
    return force


@njit(cache=True, parallel=True)
def advance(pos, vel, omega, quat, force, torque, mass, inertia, mass_scale,
            adj_start, adj, f, c, mom, wall_start, wf, wc, wmom,
            gravity, alpha, dt, ref_pos, move_limit2):
    """One step for every body. Returns (bodies moved farther than sqrt(move_limit2) from ``ref_pos``,
    bodies with a non-finite state)."""
    n = pos.shape[0]
    n_moved = 0
    n_nonfinite = 0
    for p in prange(n):
        fx = mass[p] * gravity[0]
        fy = mass[p] * gravity[1]
        fz = mass[p] * gravity[2]
        tx = ty = tz = 0.0
        xp, yp, zp = pos[p, 0], pos[p, 1], pos[p, 2]
        for s in range(adj_start[p], adj_start[p + 1]):
            e = adj[s]
            sign = 1.0
            if e < 0:
                e = -e - 1
                sign = -1.0
            gx, gy, gz = sign * f[e, 0], sign * f[e, 1], sign * f[e, 2]
            ax, ay, az = c[e, 0] - xp, c[e, 1] - yp, c[e, 2] - zp
            fx += gx
            fy += gy
            fz += gz
            tx += ay * gz - az * gy + sign * mom[e, 0]
            ty += az * gx - ax * gz + sign * mom[e, 1]
            tz += ax * gy - ay * gx + sign * mom[e, 2]
        for e in range(wall_start[p], wall_start[p + 1]):
            gx, gy, gz = wf[e, 0], wf[e, 1], wf[e, 2]
            ax, ay, az = wc[e, 0] - xp, wc[e, 1] - yp, wc[e, 2] - zp
            fx += gx
            fy += gy
            fz += gz
            tx += ay * gz - az * gy + wmom[e, 0]
            ty += az * gx - ax * gz + wmom[e, 1]
            tz += ax * gy - ay * gx + wmom[e, 2]
        force[p, 0], force[p, 1], force[p, 2] = fx, fy, fz
        torque[p, 0], torque[p, 1], torque[p, 2] = tx, ty, tz
        im = dt / (mass_scale[p] * mass[p])
        ii = dt / (mass_scale[p] * inertia[p, 0])
        vx = vel[p, 0] + _damped(fx, vel[p, 0], alpha) * im
        vy = vel[p, 1] + _damped(fy, vel[p, 1], alpha) * im
        vz = vel[p, 2] + _damped(fz, vel[p, 2], alpha) * im
        wx = omega[p, 0] + _damped(tx, omega[p, 0], alpha) * ii
        wy = omega[p, 1] + _damped(ty, omega[p, 1], alpha) * ii
        wz = omega[p, 2] + _damped(tz, omega[p, 2], alpha) * ii
        vel[p, 0], vel[p, 1], vel[p, 2] = vx, vy, vz
        omega[p, 0], omega[p, 1], omega[p, 2] = wx, wy, wz
        xp += vx * dt
        yp += vy * dt
        zp += vz * dt
        pos[p, 0], pos[p, 1], pos[p, 2] = xp, yp, zp
        # dq = ½ dt (0, ω) ⊗ q
        qw, qx, qy, qz = quat[p, 0], quat[p, 1], quat[p, 2], quat[p, 3]
        h = 0.5 * dt
        nw = qw + h * (-wx * qx - wy * qy - wz * qz)
        nx = qx + h * (wx * qw + wy * qz - wz * qy)
        ny = qy + h * (wy * qw + wz * qx - wx * qz)
        nz = qz + h * (wz * qw + wx * qy - wy * qx)
        qn = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        quat[p, 0], quat[p, 1], quat[p, 2], quat[p, 3] = nw / qn, nx / qn, ny / qn, nz / qn
        ddx = xp - ref_pos[p, 0]
        ddy = yp - ref_pos[p, 1]
        ddz = zp - ref_pos[p, 2]
        if ddx * ddx + ddy * ddy + ddz * ddz > move_limit2:
            n_moved += 1
        if not (math.isfinite(xp + yp + zp) and math.isfinite(vx + vy + vz) and math.isfinite(wx + wy + wz)):
            n_nonfinite += 1
    return n_moved, n_nonfinite


@njit(cache=True)
def _body_stiffness(n, radius, pi, pj, wp, emod, kn_ks):
    """Per body: translational stiffness Σ max(Kn, Ks) and rotational Σ (Ks·R² + Kr) over every listed
    neighbour pair, touching or not: no other contact can form before the next rebuild."""
    kt = np.zeros(n)
    kr = np.zeros(n)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        kn, ks, krr, rm = pair_stiffness(emod, kn_ks, radius[i], radius[j])
        kt[i] += max(kn, ks)
        kt[j] += max(kn, ks)
        kr[i] += ks * radius[i] ** 2 + krr
        kr[j] += ks * radius[j] ** 2 + krr
    for k in range(wp.shape[0]):
        p = wp[k]
        kn, ks, krr, rm = wall_stiffness(emod, kn_ks, radius[p])
        kt[p] += max(kn, ks)
        kr[p] += ks * radius[p] ** 2 + krr
    return kt, kr


def body_timesteps(particles, contacts, law) -> np.ndarray:
    """PFC-style estimate sqrt(s·m_i / k_i) per body [n] (s), the smaller of translation and rotation.

    k_i sums the body's neighbour pairs (every contact it can make before the next rebuild). A body
    without any counts one contact with an equal sphere, which bounds its free flight. Leapfrog is
    stable for dt < sqrt(2 m / k) on a single contact, so the estimate carries a margin of √2 before
    any safety factor.
    """
    p = particles
    kt, kr = _body_stiffness(p.n, p.radius, contacts.pi, contacts.pj, contacts.wp, law.emod, law.kn_ks)
    alone = kt == 0.0
    if alone.any():
        r = p.radius[alone]
        kn = law.emod * np.pi * r / 2.0  # Eq. 3 with R1 = R2 = r
        ks = kn / law.kn_ks
        kt[alone] = np.maximum(kn, ks)
        kr[alone] = ks * r**2 + ks * (r / 2.0) ** 2  # Eqs. 6-7: Rm = r/2
    dt_t = np.sqrt(p.mass * p.mass_scale / kt)
    dt_r = np.sqrt(p.inertia[:, 0] * p.mass_scale / kr)
    return np.minimum(dt_t, dt_r)


def critical_timestep(particles, contacts, law) -> float:
    """The smallest of :func:`body_timesteps`, s."""
    return float(body_timesteps(particles, contacts, law).min()) if particles.n else math.inf
