"""Interaction loops: narrow phase and contact law over the contact lists, one kernel per pair kind.

Each kernel runs in parallel over the rows of its list and writes only that row (history and outputs),
so there are no races. It returns the number of rows whose overlap exceeds ``max_overlap`` times the
smaller radius, the largest overlap ratio and the row where it occurs (for diagnosis).
"""

from __future__ import annotations

import math

from numba import njit, prange

from .integrator import rotate
from .law import linear_rolling, pair_stiffness, wall_stiffness
from .shapes.gjk import core_query, support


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


# -- rounded polyhedra (Section 2.1) -------------------------------------------------------------------


@njit(cache=True, inline="always")
def _motion(vel, omega, radius, i, j, dt):
    """Upper bound of how much the gap between bodies i and j can close in one step, m."""
    dvx = vel[j, 0] - vel[i, 0]
    dvy = vel[j, 1] - vel[i, 1]
    dvz = vel[j, 2] - vel[i, 2]
    wi = math.sqrt(omega[i, 0] ** 2 + omega[i, 1] ** 2 + omega[i, 2] ** 2)
    wj = math.sqrt(omega[j, 0] ** 2 + omega[j, 1] ** 2 + omega[j, 2] ** 2)
    return (math.sqrt(dvx * dvx + dvy * dvy + dvz * dvz) + wi * radius[i] + wj * radius[j]) * dt


@njit(cache=True, parallel=True)
def polyhedron_polyhedron(pos, vel, omega, quat, radius, size, shape, verts, vstart, nstart, nbr, rounding,
                          pi, pj, fs, mom, f, c, nrm, hint, gap, ov, cn, emod, kn_ks, mu, dt, max_overlap, tol):
    """Rounded polyhedra (first body i, second j): GJK/EPA on the cores, d_p = d_s − r1 − r2 (Eq. 1).

    The normal comes from the core query (from i to j); the contact point is the middle of the overlap
    along it, between the two rounded surfaces: ½ (p_a + r1 n + p_b − r2 n). Kn follows Eq. 3 with the
    volume-equivalent radii; no rolling resistance (Section 2.2). A pair whose gap lower bound stays
    positive after this step's largest possible approach is skipped (conservative advancement), and
    each query starts from the last normal and support vertices (``nrm``, ``hint``: warm-start caches;
    ``ov``, ``cn``: outputs, the overlap and the normal of each queried row). Returns (rows beyond max_overlap,
    worst overlap ratio, failed queries)."""
    m = pi.shape[0]
    n_bad = 0
    n_fail = 0
    worst = 0.0
    for k in prange(m):
        i = pi[k]
        j = pj[k]
        if gap[k] > 0.0:
            gap[k] -= _motion(vel, omega, radius, i, j, dt)
            if gap[k] > 0.0:
                ov[k] = -gap[k]
                _open_row(k, fs, mom, f)
                continue
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        bound = radius[i] + radius[j]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= bound * bound:  # bounding spheres apart
            gap[k] = math.sqrt(d2) - bound
            ov[k] = -gap[k]
            _open_row(k, fs, mom, f)
            continue
        si = size[i]
        sj = size[j]
        ki = shape[i]
        kj = shape[j]
        status, dist, nx, ny, nz, pax, pay, paz, pbx, pby, pbz, ha, hb, iters = core_query(
            verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, nrm[k, 0], nrm[k, 1], nrm[k, 2],
            hint[k, 0], hint[k, 1], tol * min(si, sj))
        if status < 0:
            n_fail += 1
        nrm[k, 0], nrm[k, 1], nrm[k, 2] = nx, ny, nz
        cn[k, 0], cn[k, 1], cn[k, 2] = nx, ny, nz
        hint[k, 0], hint[k, 1] = ha, hb
        ri = si * rounding[ki]
        rj = sj * rounding[kj]
        overlap = ri + rj - dist  # −d_p, Eq. 1
        ov[k] = overlap
        if overlap <= 0.0:
            gap[k] = -overlap
            _open_row(k, fs, mom, f)
            continue
        gap[k] = 0.0
        ratio = overlap / min(si, sj)
        if ratio > max_overlap:
            n_bad += 1
        worst = max(worst, ratio)
        cx = 0.5 * (pax + pbx + (ri - rj) * nx)
        cy = 0.5 * (pay + pby + (ri - rj) * ny)
        cz = 0.5 * (paz + pbz + (ri - rj) * nz)
        c[k, 0], c[k, 1], c[k, 2] = cx, cy, cz
        aix, aiy, aiz = cx - pos[i, 0], cy - pos[i, 1], cz - pos[i, 2]
        ajx, ajy, ajz = cx - pos[j, 0], cy - pos[j, 1], cz - pos[j, 2]
        wix, wiy, wiz = omega[i, 0], omega[i, 1], omega[i, 2]
        wjx, wjy, wjz = omega[j, 0], omega[j, 1], omega[j, 2]
        # velocity of each body at the contact point: v + ω × (c − x)
        dvx = vel[j, 0] + wjy * ajz - wjz * ajy - vel[i, 0] - (wiy * aiz - wiz * aiy)
        dvy = vel[j, 1] + wjz * ajx - wjx * ajz - vel[i, 1] - (wiz * aix - wix * aiz)
        dvz = vel[j, 2] + wjx * ajy - wjy * ajx - vel[i, 2] - (wix * aiy - wiy * aix)
        spin = 0.5 * ((wix + wjx) * nx + (wiy + wjy) * ny + (wiz + wjz) * nz) * dt
        kn, ks, kr, rm = pair_stiffness(emod, kn_ks, si, sj)  # Eq. 3 with the volume-equivalent radii
        fo, fsn, mn = linear_rolling(kn, ks, 0.0, rm, mu, 0.0, overlap, nx, ny, nz, dvx, dvy, dvz, 0.0, 0.0, 0.0,
                                     spin, dt, fs[k, 0], fs[k, 1], fs[k, 2], 0.0, 0.0, 0.0)
        for a in range(3):
            f[k, a] = fo[a]
            fs[k, a] = fsn[a]
            mom[k, a] = 0.0
    return n_bad, worst, n_fail


@njit(cache=True, parallel=True)
def polyhedron_wall(pos, vel, omega, quat, size, shape, verts, vstart, nstart, nbr, rounding, wp, ww, fs, mom, f,
                    c, kn_out, whint, wov, wall_point, wall_normal, wall_vel, wall_mu, emod, kn_ks, dt, max_overlap):
    """Rounded polyhedron (first body) against a wall, through the support point along the wall normal.

    The overlap is that of the deepest core vertex, d = r − (v − w)·n_w; the contact point is the mean
    of the core vertices that penetrate, weighted by their penetration, moved onto the middle of the
    overlap (a face resting flat on the wall then bears its load at the face's centre). Kn = Emod·π·R
    with R the volume-equivalent radius (the sphere–wall rule of grainlab.law)."""
    m = wp.shape[0]
    n_bad = 0
    worst = 0.0
    for k in prange(m):
        p = wp[k]
        w = ww[k]
        s = size[p]
        sh = shape[p]
        r = s * rounding[sh]
        wnx, wny, wnz = wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2]
        # deepest core vertex: support of the body along −n_w (body frame: Qᵀ(−n_w))
        qw, qx, qy, qz = quat[p, 0], quat[p, 1], quat[p, 2], quat[p, 3]
        bx, by, bz = rotate(qw, qx, qy, qz, -wnx, -wny, -wnz, -1.0)
        v = support(verts, nstart, nbr, vstart[sh], vstart[sh + 1], bx, by, bz, whint[k])
        whint[k] = v
        ox = pos[p, 0] - wall_point[w, 0]
        oy = pos[p, 1] - wall_point[w, 1]
        oz = pos[p, 2] - wall_point[w, 2]
        vx, vy, vz = rotate(qw, qx, qy, qz, verts[v, 0], verts[v, 1], verts[v, 2], 1.0)
        overlap = r - (ox * wnx + oy * wny + oz * wnz + s * (vx * wnx + vy * wny + vz * wnz))
        wov[k] = overlap
        if overlap <= 0.0:
            _open_row(k, fs, mom, f)
            kn_out[k] = 0.0
            continue
        ratio = overlap / s
        if ratio > max_overlap:
            n_bad += 1
        worst = max(worst, ratio)
        sx = sy = sz = sw = 0.0
        for u in range(vstart[sh], vstart[sh + 1]):
            ux, uy, uz = rotate(qw, qx, qy, qz, verts[u, 0], verts[u, 1], verts[u, 2], 1.0)
            depth = r - (ox * wnx + oy * wny + oz * wnz + s * (ux * wnx + uy * wny + uz * wnz))
            if depth > 0.0:
                sx += depth * ux
                sy += depth * uy
                sz += depth * uz
                sw += depth
        hx = r - 0.5 * overlap  # from the core points to the middle of the overlap, against n_w
        cx = pos[p, 0] + s * sx / sw - hx * wnx
        cy = pos[p, 1] + s * sy / sw - hx * wny
        cz = pos[p, 2] + s * sz / sw - hx * wnz
        c[k, 0], c[k, 1], c[k, 2] = cx, cy, cz
        nx, ny, nz = -wnx, -wny, -wnz
        ax, ay, az = cx - pos[p, 0], cy - pos[p, 1], cz - pos[p, 2]
        wx, wy, wz = omega[p, 0], omega[p, 1], omega[p, 2]
        dvx = wall_vel[w, 0] - vel[p, 0] - (wy * az - wz * ay)
        dvy = wall_vel[w, 1] - vel[p, 1] - (wz * ax - wx * az)
        dvz = wall_vel[w, 2] - vel[p, 2] - (wx * ay - wy * ax)
        spin = 0.5 * (wx * nx + wy * ny + wz * nz) * dt
        kn, ks, kr, rm = wall_stiffness(emod, kn_ks, s)
        fo, fsn, mn = linear_rolling(kn, ks, 0.0, rm, wall_mu[w], 0.0, overlap, nx, ny, nz, dvx, dvy, dvz, 0.0, 0.0,
                                     0.0, spin, dt, fs[k, 0], fs[k, 1], fs[k, 2], 0.0, 0.0, 0.0)
        for a in range(3):
            f[k, a] = fo[a]
            fs[k, a] = fsn[a]
            mom[k, a] = 0.0
        kn_out[k] = kn
    return n_bad, worst
