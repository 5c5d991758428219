"""Interaction loops: narrow phase and contact law over the contact lists, one kernel per pair kind.

Each kernel runs in parallel over the rows of its list and writes only that row (history and outputs),
so there are no races. It returns the number of rows whose overlap exceeds ``max_overlap`` times the
smaller radius, the largest overlap ratio and the row where it occurs (for diagnosis).
"""

from __future__ import annotations

import math

from numba import njit, prange

from .law import linear_rolling, pair_stiffness, wall_stiffness


@njit(cache=True, inline="always")
def _open_row(k, fs, mom, f):
    """The pair does not touch: its history is dropped and it exerts nothing."""
    for a in range(3):
        fs[k, a] = 0.0
        mom[k, a] = 0.0
        f[k, a] = 0.0


@njit(cache=True, inline="always")
def _resolve_row(k, kn, ks, kr, rm, mu, mu_r, overlap, nx, ny, nz, dvx, dvy, dvz, dwx, dwy, dwz, spin, dt,
                 fs, mom, f, c, pos, b, li):
    """Apply the law to row k and store its history, force on body 1 and contact point pos[b] + li·n."""
    fo, fsn, mn = linear_rolling(kn, ks, kr, rm, mu, mu_r, overlap, nx, ny, nz, dvx, dvy, dvz, dwx, dwy, dwz,
                                 spin, dt, fs[k, 0], fs[k, 1], fs[k, 2], mom[k, 0], mom[k, 1], mom[k, 2])
    for a in range(3):
        f[k, a] = fo[a]
        fs[k, a] = fsn[a]
        mom[k, a] = mn[a]
    c[k, 0] = pos[b, 0] + li * nx
    c[k, 1] = pos[b, 1] + li * ny
    c[k, 2] = pos[b, 2] + li * nz


@njit(cache=True, parallel=True)
def sphere_sphere(pos, vel, omega, radius, pi, pj, fs, mom, f, c, emod, kn_ks, mu, mu_r, dt, max_overlap):
    m = pi.shape[0]
    n_bad = 0
    worst = 0.0
    for k in prange(m):
        i = pi[k]
        j = pj[k]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        ri = radius[i]
        rj = radius[j]
        rs = ri + rj
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= rs * rs:
            _open_row(k, fs, mom, f)
            continue
        d = math.sqrt(d2)
        if d == 0.0:  # coincident centres: any direction is a normal
            d, dx, dy, dz = 1e-300, 1e-300, 0.0, 0.0
        nx, ny, nz = dx / d, dy / d, dz / d
        overlap = rs - d
        ratio = overlap / min(ri, rj)
        if ratio > max_overlap:
            n_bad += 1
        worst = max(worst, ratio)
        li = ri - 0.5 * overlap  # contact point in the middle of the overlap
        lj = rj - 0.5 * overlap
        wix, wiy, wiz = omega[i, 0], omega[i, 1], omega[i, 2]
        wjx, wjy, wjz = omega[j, 0], omega[j, 1], omega[j, 2]
        # velocity of each body at the contact point: v + ω × (c − x)
        dvx = vel[j, 0] - lj * (wjy * nz - wjz * ny) - vel[i, 0] - li * (wiy * nz - wiz * ny)
        dvy = vel[j, 1] - lj * (wjz * nx - wjx * nz) - vel[i, 1] - li * (wiz * nx - wix * nz)
        dvz = vel[j, 2] - lj * (wjx * ny - wjy * nx) - vel[i, 2] - li * (wix * ny - wiy * nx)
        spin = 0.5 * ((wix + wjx) * nx + (wiy + wjy) * ny + (wiz + wjz) * nz) * dt
        kn, ks, kr, rm = pair_stiffness(emod, kn_ks, ri, rj)
        _resolve_row(k, kn, ks, kr, rm, mu, mu_r, overlap, nx, ny, nz, dvx, dvy, dvz, wjx - wix, wjy - wiy,
                     wjz - wiz, spin, dt, fs, mom, f, c, pos, i, li)
    return n_bad, worst


@njit(cache=True, parallel=True)
def sphere_wall(pos, vel, omega, radius, wp, ww, fs, mom, f, c, kn_out, wall_point, wall_normal, wall_vel,
                wall_mu, wall_mur, emod, kn_ks, dt, max_overlap):
    """Sphere (first body) against a wall; the contact normal points from the sphere into the wall."""
    m = wp.shape[0]
    n_bad = 0
    worst = 0.0
    for k in prange(m):
        p = wp[k]
        w = ww[k]
        r = radius[p]
        nx, ny, nz = -wall_normal[w, 0], -wall_normal[w, 1], -wall_normal[w, 2]
        dist = -((pos[p, 0] - wall_point[w, 0]) * nx + (pos[p, 1] - wall_point[w, 1]) * ny
                 + (pos[p, 2] - wall_point[w, 2]) * nz)
        overlap = r - dist
        if overlap <= 0.0:
            _open_row(k, fs, mom, f)
            kn_out[k] = 0.0
            continue
        ratio = overlap / r
        if ratio > max_overlap:
            n_bad += 1
        worst = max(worst, ratio)
        li = r - 0.5 * overlap
        wx, wy, wz = omega[p, 0], omega[p, 1], omega[p, 2]
        dvx = wall_vel[w, 0] - vel[p, 0] - li * (wy * nz - wz * ny)
        dvy = wall_vel[w, 1] - vel[p, 1] - li * (wz * nx - wx * nz)
        dvz = wall_vel[w, 2] - vel[p, 2] - li * (wx * ny - wy * nx)
        spin = 0.5 * (wx * nx + wy * ny + wz * nz) * dt
        kn, ks, kr, rm = wall_stiffness(emod, kn_ks, r)
        _resolve_row(k, kn, ks, kr, rm, wall_mu[w], wall_mur[w], overlap, nx, ny, nz, dvx, dvy, dvz, -wx, -wy,
                     -wz, spin, dt, fs, mom, f, c, pos, p, li)
        kn_out[k] = kn
    return n_bad, worst


@njit(cache=True)
def wall_totals(ww, f, kn, force_out, stiff_out):
    """Force of the bodies on each wall [w, 3] and the sum of contact normal stiffnesses [w] (serial: fixed order)."""
    force_out[:] = 0.0
    stiff_out[:] = 0.0
    for k in range(ww.shape[0]):
        w = ww[k]
        for a in range(3):
            force_out[w, a] -= f[k, a]
        stiff_out[w] += kn[k]
