"""Interaction loops: narrow phase and contact law over the contact lists, one kernel per body kind.

Each kernel runs in parallel over the bodies. Body i applies the law to its own rows (the pairs where
it is first, then its wall rows), stores their history and outputs, and sums their forces and torques
on itself, after gravity, into ``force``/``torque`` [n, 3]. The reaction on the second body of each
pair is left in the row (``f``: force on the first body, ``tj``: torque on the second) for the
integrator to gather (:func:`grainlab.engine.integrator.advance`). Every row is written by one thread only,
so there are no races, and each sum runs in a fixed order. A kernel returns the number of rows whose
overlap exceeds ``max_overlap`` times the smaller radius.
"""

from __future__ import annotations

import math

from numba import njit, prange

from grainlab.engine import quaternion
from grainlab.engine.law import linear_rolling, pair_stiffness, wall_stiffness
from grainlab.engine.narrowphase import core_query_cached, support


@njit(cache=True, inline="always")
def _open_row(k, fs, mom, f, tj):
    """The pair does not touch: its history is dropped and it exerts nothing."""
    for a in range(3):
        fs[k, a] = 0.0
        mom[k, a] = 0.0
        f[k, a] = 0.0
        tj[k, a] = 0.0


@njit(cache=True, inline="always")
def _store(k, fo, fsn, mn, f, fs, mom):
    for a in range(3):
        f[k, a] = fo[a]
        fs[k, a] = fsn[a]
        mom[k, a] = mn[a]


@njit(cache=True, inline="always")
def _moment(ax, ay, az, fo, mn):
    """a × f + m: the torque about a centre of a force f applied at a from it, plus a moment m."""
    return (ay * fo[2] - az * fo[1] + mn[0], az * fo[0] - ax * fo[2] + mn[1], ax * fo[1] - ay * fo[0] + mn[2])


# Sphere pairs go through the law in blocks of BLOCK rows: a scalar pass gathers each row's raw
# inputs into a per-thread scratch buffer (one slot of BLOCK doubles per field), the law runs over
# the block as one branch-free loop that the compiler turns into SIMD code, and a scalar pass
# scatters the results to the rows and the bodies. Slot indices are compile-time constants.
BLOCK = 64
(_DX, _DY, _DZ, _RI, _RJ, _VX, _VY, _VZ, _WIX, _WIY, _WIZ, _WJX, _WJY, _WJZ, _HX, _HY, _HZ, _MX, _MY, _MZ,
 _FX, _FY, _FZ, _TIX, _TIY, _TIZ, _TJX, _TJY, _TJZ, _ROW) = range(30)
SLOTS = 30  # _ROW: the row of each block entry (a double holds any row index exactly)
# wall rows reuse the slots: normal, radius, overlap, velocity at the contact point, −ω, spin, μ, μr
# (in), and the contact's Kn (out)
_NX, _NY, _NZ, _R, _OV, _SPIN, _MU, _MUR, _KN = _DX, _DY, _DZ, _RI, _RJ, _WJX, _WJY, _WJZ, _TJX


@njit(cache=True, inline="always")
def _sphere_block(buf, count, emod, kn_ks, mu, mu_r, dt, max_overlap):
    """The law (Eqs. 2–9) on ``count`` sphere pairs of the block: inputs in slots _DX…_MZ, results in
    _FX…_TJZ (force on body 1, torques on bodies 1 and 2 about their centres, history in _HX…_MZ).
    Every row of the block touches (the gather keeps the others out). Returns the rows whose overlap
    exceeds max_overlap × the smaller radius."""
    block_bad = 0
    for t in range(count):
        dx, dy, dz = buf[_DX * BLOCK + t], buf[_DY * BLOCK + t], buf[_DZ * BLOCK + t]
        ri, rj = buf[_RI * BLOCK + t], buf[_RJ * BLOCK + t]
        wix, wiy, wiz = buf[_WIX * BLOCK + t], buf[_WIY * BLOCK + t], buf[_WIZ * BLOCK + t]
        wjx, wjy, wjz = buf[_WJX * BLOCK + t], buf[_WJY * BLOCK + t], buf[_WJZ * BLOCK + t]
        rs = ri + rj
        d2 = dx * dx + dy * dy + dz * dz
        d = math.sqrt(max(d2, 1e-300))  # coincident centres: any direction is a normal
        inv = 1.0 / d
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        nx = nx if d2 > 0.0 else 1.0
        overlap = rs - d
        rmin = min(ri, rj)
        block_bad += 1 if overlap > max_overlap * rmin else 0
        li = ri - 0.5 * overlap  # contact point x_i + li·n, in the middle of the overlap
        lj = rj - 0.5 * overlap
        # relative velocity at the contact point: v + ω × (c − x) of body 2 minus that of body 1
        dvx = buf[_VX * BLOCK + t] - lj * (wjy * nz - wjz * ny) - li * (wiy * nz - wiz * ny)
        dvy = buf[_VY * BLOCK + t] - lj * (wjz * nx - wjx * nz) - li * (wiz * nx - wix * nz)
        dvz = buf[_VZ * BLOCK + t] - lj * (wjx * ny - wjy * nx) - li * (wix * ny - wiy * nx)
        spin = 0.5 * ((wix + wjx) * nx + (wiy + wjy) * ny + (wiz + wjz) * nz) * dt
        kn, ks, kr, rm = pair_stiffness(emod, kn_ks, ri, rj)
        fox, foy, foz, fsx, fsy, fsz, mx, my, mz = linear_rolling(
            kn, ks, kr, rm, mu, mu_r, overlap, nx, ny, nz, dvx, dvy, dvz, wjx - wix, wjy - wiy, wjz - wiz, spin, dt,
            buf[_HX * BLOCK + t], buf[_HY * BLOCK + t], buf[_HZ * BLOCK + t], buf[_MX * BLOCK + t],
            buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t])
        cx, cy, cz = ny * foz - nz * foy, nz * fox - nx * foz, nx * foy - ny * fox  # n × f
        buf[_FX * BLOCK + t], buf[_FY * BLOCK + t], buf[_FZ * BLOCK + t] = fox, foy, foz
        buf[_HX * BLOCK + t], buf[_HY * BLOCK + t], buf[_HZ * BLOCK + t] = fsx, fsy, fsz
        buf[_MX * BLOCK + t], buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t] = mx, my, mz
        buf[_TIX * BLOCK + t] = li * cx + mx  # on body 1: f at li·n, plus m
        buf[_TIY * BLOCK + t] = li * cy + my
        buf[_TIZ * BLOCK + t] = li * cz + mz
        buf[_TJX * BLOCK + t] = lj * cx - mx  # on body 2: −f at −lj·n, minus m
        buf[_TJY * BLOCK + t] = lj * cy - my
        buf[_TJZ * BLOCK + t] = lj * cz - mz
    return block_bad


@njit(cache=True, inline="always")
def _wall_block(buf, count, emod, kn_ks, dt):
    """The law on ``count`` sphere–wall rows of the block (wall slots in, _FX…_TIZ and the history out):
    a wall is a body of infinite radius (:func:`grainlab.engine.law.wall_stiffness`); rows apart give zeros."""
    for t in range(count):
        nx, ny, nz = buf[_NX * BLOCK + t], buf[_NY * BLOCK + t], buf[_NZ * BLOCK + t]
        r, overlap = buf[_R * BLOCK + t], buf[_OV * BLOCK + t]
        g = 1.0 if overlap > 0.0 else 0.0
        kn, ks, kr, rm = wall_stiffness(emod, kn_ks, r)
        fox, foy, foz, fsx, fsy, fsz, mx, my, mz = linear_rolling(
            kn, ks, kr, rm, buf[_MU * BLOCK + t], buf[_MUR * BLOCK + t], overlap, nx, ny, nz, buf[_VX * BLOCK + t],
            buf[_VY * BLOCK + t], buf[_VZ * BLOCK + t], buf[_WIX * BLOCK + t], buf[_WIY * BLOCK + t],
            buf[_WIZ * BLOCK + t], buf[_SPIN * BLOCK + t], dt, buf[_HX * BLOCK + t], buf[_HY * BLOCK + t],
            buf[_HZ * BLOCK + t], buf[_MX * BLOCK + t], buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t])
        fox, foy, foz = g * fox, g * foy, g * foz
        mx, my, mz = g * mx, g * my, g * mz
        li = r - 0.5 * overlap
        buf[_FX * BLOCK + t], buf[_FY * BLOCK + t], buf[_FZ * BLOCK + t] = fox, foy, foz
        buf[_HX * BLOCK + t], buf[_HY * BLOCK + t], buf[_HZ * BLOCK + t] = g * fsx, g * fsy, g * fsz
        buf[_MX * BLOCK + t], buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t] = mx, my, mz
        buf[_TIX * BLOCK + t] = li * (ny * foz - nz * foy) + mx  # f at li·n from the centre, plus m
        buf[_TIY * BLOCK + t] = li * (nz * fox - nx * foz) + my
        buf[_TIZ * BLOCK + t] = li * (nx * foy - ny * fox) + mz
        buf[_KN * BLOCK + t] = g * kn


@njit(cache=True, inline="always")
def _sphere_pairs(k0, k1, pos, vel, omega, radius, pi, pj, fs, mom, f, tj, emod, kn_ks, mu, mu_r, dt, max_overlap,
                  force, torque, buf):
    """Pair rows k0…k1−1 (normal from body 1 to body 2): rows apart are cleared at once, touching ones
    go through the law block by block; adds each row's force and torque on its first body to
    ``force``/``torque`` in row order. Returns the rows beyond max_overlap."""
    pair_bad = 0
    k = k0
    while k < k1:
        count = 0
        while k < k1 and count < BLOCK:  # gather the next BLOCK touching rows
            i = pi[k]
            j = pj[k]
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2]
            rs = radius[i] + radius[j]
            if dx * dx + dy * dy + dz * dz >= rs * rs:
                _open_row(k, fs, mom, f, tj)
                k += 1
                continue
            t = count
            buf[_ROW * BLOCK + t] = k
            buf[_DX * BLOCK + t], buf[_DY * BLOCK + t], buf[_DZ * BLOCK + t] = dx, dy, dz
            buf[_RI * BLOCK + t] = radius[i]
            buf[_RJ * BLOCK + t] = radius[j]
            buf[_VX * BLOCK + t] = vel[j, 0] - vel[i, 0]
            buf[_VY * BLOCK + t] = vel[j, 1] - vel[i, 1]
            buf[_VZ * BLOCK + t] = vel[j, 2] - vel[i, 2]
            buf[_WIX * BLOCK + t], buf[_WIY * BLOCK + t], buf[_WIZ * BLOCK + t] = omega[i, 0], omega[i, 1], omega[i, 2]
            buf[_WJX * BLOCK + t], buf[_WJY * BLOCK + t], buf[_WJZ * BLOCK + t] = omega[j, 0], omega[j, 1], omega[j, 2]
            buf[_HX * BLOCK + t], buf[_HY * BLOCK + t], buf[_HZ * BLOCK + t] = fs[k, 0], fs[k, 1], fs[k, 2]
            buf[_MX * BLOCK + t], buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t] = mom[k, 0], mom[k, 1], mom[k, 2]
            count += 1
            k += 1
        pair_bad += _sphere_block(buf, count, emod, kn_ks, mu, mu_r, dt, max_overlap)
        for t in range(count):  # scatter
            r = int(buf[_ROW * BLOCK + t])
            i = pi[r]
            for a in range(3):
                fo = buf[(_FX + a) * BLOCK + t]
                f[r, a] = fo
                fs[r, a] = buf[(_HX + a) * BLOCK + t]
                mom[r, a] = buf[(_MX + a) * BLOCK + t]
                tj[r, a] = buf[(_TJX + a) * BLOCK + t]
                force[i, a] += fo
                torque[i, a] += buf[(_TIX + a) * BLOCK + t]
    return pair_bad


@njit(cache=True, parallel=True)
def sphere_forces(pos, vel, omega, radius, mass, gravity, pi, pj, row_start, fs, mom, f, tj,
                  wall_start, wp, ww, wfs, wmom, wf, wc, wkn, wall_point, wall_normal, wall_vel, wall_mu, wall_mur,
                  emod, kn_ks, mu, mu_r, dt, max_overlap, force, torque, scratch):
    """Spheres: gravity, pair rows (normal from i to j), then wall rows (normal from the sphere into the
    wall). The bodies are cut into one contiguous range per row of ``scratch`` [parts, SLOTS·BLOCK]
    (``parts`` = Numba's thread pool size, whatever the number of threads in use), each with its block
    buffer; a body's sum runs in the same order whichever thread takes its range."""
    n = pos.shape[0]
    parts = scratch.shape[0]
    n_bad = 0
    for t in prange(parts):
        b0 = t * n // parts
        b1 = (t + 1) * n // parts
        for i in range(b0, b1):
            for a in range(3):
                force[i, a] = mass[i] * gravity[a]
                torque[i, a] = 0.0
        pair_rows = _sphere_pairs(row_start[b0], row_start[b1], pos, vel, omega, radius, pi, pj, fs, mom, f, tj, emod,
                                  kn_ks, mu, mu_r, dt, max_overlap, force, torque, scratch[t])
        wall_rows = _sphere_walls(wall_start[b0], wall_start[b1], pos, vel, omega, radius, wp, ww, wfs, wmom, wf, wc,
                                  wkn, wall_point, wall_normal, wall_vel, wall_mu, wall_mur, emod, kn_ks, dt,
                                  max_overlap, force, torque, scratch[t])
        n_bad += pair_rows + wall_rows
    return n_bad


@njit(cache=True, inline="always")
def _sphere_walls(k0, k1, pos, vel, omega, radius, wp, ww, wfs, wmom, wf, wc, wkn, wall_point, wall_normal,
                  wall_vel, wall_mu, wall_mur, emod, kn_ks, dt, max_overlap, force, torque, buf):
    """Wall rows k0…k1−1 (normal from the sphere into the wall), block by block, added to the force
    and torque of their sphere in row order. Returns the rows beyond max_overlap."""
    wall_bad = 0
    for b in range(k0, k1, BLOCK):
        count = min(BLOCK, k1 - b)
        for t in range(count):  # gather, with the kinematics of the contact point
            k = b + t
            i = wp[k]
            w = ww[k]
            nx, ny, nz = -wall_normal[w, 0], -wall_normal[w, 1], -wall_normal[w, 2]
            ri = radius[i]
            overlap = ri + ((pos[i, 0] - wall_point[w, 0]) * nx + (pos[i, 1] - wall_point[w, 1]) * ny
                            + (pos[i, 2] - wall_point[w, 2]) * nz)
            if overlap > max_overlap * ri:
                wall_bad += 1
            li = ri - 0.5 * overlap
            wix, wiy, wiz = omega[i, 0], omega[i, 1], omega[i, 2]
            buf[_NX * BLOCK + t], buf[_NY * BLOCK + t], buf[_NZ * BLOCK + t] = nx, ny, nz
            buf[_R * BLOCK + t], buf[_OV * BLOCK + t] = ri, overlap
            buf[_VX * BLOCK + t] = wall_vel[w, 0] - vel[i, 0] - li * (wiy * nz - wiz * ny)
            buf[_VY * BLOCK + t] = wall_vel[w, 1] - vel[i, 1] - li * (wiz * nx - wix * nz)
            buf[_VZ * BLOCK + t] = wall_vel[w, 2] - vel[i, 2] - li * (wix * ny - wiy * nx)
            buf[_WIX * BLOCK + t], buf[_WIY * BLOCK + t], buf[_WIZ * BLOCK + t] = -wix, -wiy, -wiz
            buf[_SPIN * BLOCK + t] = 0.5 * (wix * nx + wiy * ny + wiz * nz) * dt
            buf[_MU * BLOCK + t], buf[_MUR * BLOCK + t] = wall_mu[w], wall_mur[w]
            buf[_HX * BLOCK + t], buf[_HY * BLOCK + t], buf[_HZ * BLOCK + t] = wfs[k, 0], wfs[k, 1], wfs[k, 2]
            buf[_MX * BLOCK + t], buf[_MY * BLOCK + t], buf[_MZ * BLOCK + t] = wmom[k, 0], wmom[k, 1], wmom[k, 2]
        _wall_block(buf, count, emod, kn_ks, dt)
        for t in range(count):  # scatter
            k = b + t
            i = wp[k]
            li = buf[_R * BLOCK + t] - 0.5 * buf[_OV * BLOCK + t]
            for a in range(3):
                fo = buf[(_FX + a) * BLOCK + t]
                wf[k, a] = fo
                wfs[k, a] = buf[(_HX + a) * BLOCK + t]
                wmom[k, a] = buf[(_MX + a) * BLOCK + t]
                wc[k, a] = pos[i, a] + li * buf[(_NX + a) * BLOCK + t]
                force[i, a] += fo
                torque[i, a] += buf[(_TIX + a) * BLOCK + t]
            wkn[k] = buf[_KN * BLOCK + t]
    return wall_bad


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


@njit(cache=True, inline="always")
def _polyhedron_pair(k, i, j, pos, vel, omega, quat, radius, size, shape, verts, vstart, nstart, nbr, rounding,
                     fs, mom, f, tj, c, nrm, hint, gap, ov, cn, emod, kn_ks, mu, dt, tol):
    """Row k of the pair list (first body i, second j): GJK/EPA on the cores, d_p = d_s − r1 − r2 (Eq. 1).

    The normal comes from the core query (from i to j); the contact point is the middle of the overlap
    along it, between the two rounded surfaces: ½ (p_a + r1 n + p_b − r2 n). Kn follows Eq. 3 with the
    volume-equivalent radii; no rolling resistance (Section 2.2). A pair whose gap lower bound stays
    positive after this step's largest possible approach is skipped (conservative advancement), and
    each query starts from the last certified facet, normal and support vertices (``nrm``, ``hint``: warm-start
    caches;
    ``ov``, ``cn``: outputs, the overlap and the normal of each queried row). Returns (touching,
    overlap ratio, query failed, force on i [3], its arm from x_i [3]). At most 30 arguments: beyond,
    Python passes them as *args, which Numba's inliner refuses."""
    zero = (0.0, 0.0, 0.0)
    if gap[k] > 0.0:
        gap[k] -= _motion(vel, omega, radius, i, j, dt)
        if gap[k] > 0.0:
            ov[k] = -gap[k]
            _open_row(k, fs, mom, f, tj)
            return False, 0.0, False, zero, zero
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    dz = pos[j, 2] - pos[i, 2]
    bound = radius[i] + radius[j]
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= bound * bound:  # bounding spheres apart
        gap[k] = math.sqrt(d2) - bound
        ov[k] = -gap[k]
        _open_row(k, fs, mom, f, tj)
        return False, 0.0, False, zero, zero
    si = size[i]
    sj = size[j]
    ki = shape[i]
    kj = shape[j]
    facet = (hint[k, 2], hint[k, 3], hint[k, 4], hint[k, 5], hint[k, 6], hint[k, 7], hint[k, 8], hint[k, 9])
    q = core_query_cached(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, nrm[k, 0], nrm[k, 1],
                          nrm[k, 2], hint[k, 0], hint[k, 1], facet, tol * min(si, sj))
    dist, nx, ny, nz = q.dist, q.nx, q.ny, q.nz
    failed = q.status < 0
    nrm[k, 0], nrm[k, 1], nrm[k, 2] = nx, ny, nz
    cn[k, 0], cn[k, 1], cn[k, 2] = nx, ny, nz
    hint[k, 0], hint[k, 1] = q.ha, q.hb
    for a in range(8):
        hint[k, 2 + a] = q.facet[a]
    ri = si * rounding[ki]
    rj = sj * rounding[kj]
    overlap = ri + rj - dist  # −d_p, Eq. 1
    ov[k] = overlap
    if overlap <= 0.0:
        gap[k] = -overlap
        _open_row(k, fs, mom, f, tj)
        return False, 0.0, failed, zero, zero
    gap[k] = 0.0
    cx = 0.5 * (q.pax + q.pbx + (ri - rj) * nx)
    cy = 0.5 * (q.pay + q.pby + (ri - rj) * ny)
    cz = 0.5 * (q.paz + q.pbz + (ri - rj) * nz)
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
    out = linear_rolling(kn, ks, 0.0, rm, mu, 0.0, overlap, nx, ny, nz, dvx, dvy, dvz, 0.0, 0.0, 0.0, spin, dt,
                         fs[k, 0], fs[k, 1], fs[k, 2], 0.0, 0.0, 0.0)
    fo, fsn = out[0:3], out[3:6]
    _store(k, fo, fsn, zero, f, fs, mom)
    tj[k, 0], tj[k, 1], tj[k, 2] = _moment(-ajx, -ajy, -ajz, fo, zero)  # −f on j at c − x_j
    return True, overlap / min(si, sj), failed, fo, (aix, aiy, aiz)


@njit(cache=True, inline="always")
def _polyhedron_wall(k, p, pos, vel, omega, quat, size, shape, verts, vstart, nstart, nbr, rounding, ww, fs, mom,
                     f, c, kn_out, whint, wov, wall_point, wall_normal, wall_vel, wall_mu, emod, kn_ks, dt):
    """Wall row k of polyhedron p (first body), through the support point along the wall normal.

    The overlap is that of the deepest core vertex, d = r − (v − w)·n_w; the contact point is the mean
    of the core vertices that penetrate, weighted by their penetration, moved onto the middle of the
    overlap (a face resting flat on the wall then bears its load at the face's centre). Kn = Emod·π·R
    with R the volume-equivalent radius (the sphere–wall rule of grainlab.engine.law). Returns (touching,
    overlap ratio, force on p [3], its arm from x_p [3])."""
    zero = (0.0, 0.0, 0.0)
    w = ww[k]
    s = size[p]
    sh = shape[p]
    r = s * rounding[sh]
    wnx, wny, wnz = wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2]
    # deepest core vertex: support of the body along −n_w (body frame: Qᵀ(−n_w))
    qw, qx, qy, qz = quat[p, 0], quat[p, 1], quat[p, 2], quat[p, 3]
    bx, by, bz = quaternion.rotate(qw, qx, qy, qz, -wnx, -wny, -wnz, -1.0)
    v = support(verts, nstart, nbr, vstart[sh], vstart[sh + 1], bx, by, bz, whint[k])
    whint[k] = v
    ox = pos[p, 0] - wall_point[w, 0]
    oy = pos[p, 1] - wall_point[w, 1]
    oz = pos[p, 2] - wall_point[w, 2]
    vx, vy, vz = quaternion.rotate(qw, qx, qy, qz, verts[v, 0], verts[v, 1], verts[v, 2], 1.0)
    overlap = r - (ox * wnx + oy * wny + oz * wnz + s * (vx * wnx + vy * wny + vz * wnz))
    wov[k] = overlap
    if overlap <= 0.0:
        _store(k, zero, zero, zero, f, fs, mom)
        kn_out[k] = 0.0
        return False, 0.0, zero, zero
    # depths in the body frame: r − (o·n_w + s·(u·Qᵀn_w)) = r − h0 + s·(u·b), b = Qᵀ(−n_w); one dot product per
    # vertex, and the depth-weighted mean of the vertices turned to the world frame once
    h0 = ox * wnx + oy * wny + oz * wnz
    sx = sy = sz = sw = 0.0
    for u in range(vstart[sh], vstart[sh + 1]):
        depth = r - h0 + s * (verts[u, 0] * bx + verts[u, 1] * by + verts[u, 2] * bz)
        if depth > 0.0:
            sx += depth * verts[u, 0]
            sy += depth * verts[u, 1]
            sz += depth * verts[u, 2]
            sw += depth
    if sw <= 0.0:  # the support's own depth rounded to zero in the body frame: it alone bears the load
        sx, sy, sz, sw = verts[v, 0], verts[v, 1], verts[v, 2], 1.0
    sx, sy, sz = quaternion.rotate(qw, qx, qy, qz, sx, sy, sz, 1.0)
    hx = r - 0.5 * overlap  # from the core points to the middle of the overlap, against n_w
    ax = s * sx / sw - hx * wnx
    ay = s * sy / sw - hx * wny
    az = s * sz / sw - hx * wnz
    c[k, 0], c[k, 1], c[k, 2] = pos[p, 0] + ax, pos[p, 1] + ay, pos[p, 2] + az
    nx, ny, nz = -wnx, -wny, -wnz
    wx, wy, wz = omega[p, 0], omega[p, 1], omega[p, 2]
    dvx = wall_vel[w, 0] - vel[p, 0] - (wy * az - wz * ay)
    dvy = wall_vel[w, 1] - vel[p, 1] - (wz * ax - wx * az)
    dvz = wall_vel[w, 2] - vel[p, 2] - (wx * ay - wy * ax)
    spin = 0.5 * (wx * nx + wy * ny + wz * nz) * dt
    kn, ks, kr, rm = wall_stiffness(emod, kn_ks, s)
    out = linear_rolling(kn, ks, 0.0, rm, wall_mu[w], 0.0, overlap, nx, ny, nz, dvx, dvy, dvz, 0.0, 0.0, 0.0, spin,
                         dt, fs[k, 0], fs[k, 1], fs[k, 2], 0.0, 0.0, 0.0)
    fo, fsn = out[0:3], out[3:6]
    _store(k, fo, fsn, zero, f, fs, mom)
    kn_out[k] = kn
    return True, overlap / s, fo, (ax, ay, az)


@njit(cache=True, parallel=True)
def polyhedron_forces(pos, vel, omega, quat, radius, size, shape, mass, gravity, verts, vstart, nstart, nbr,
                      rounding, pj, row_start, fs, mom, f, tj, c, nrm, hint, gap, ov, cn,
                      wall_start, ww, wfs, wmom, wf, wc, wkn, whint, wov, wall_point, wall_normal, wall_vel,
                      wall_mu, emod, kn_ks, mu, dt, max_overlap, tol, force, torque):
    """Rounded polyhedra (Section 2.1): gravity, pair rows (:func:`_polyhedron_pair`), then wall rows
    (:func:`_polyhedron_wall`). Returns (rows beyond max_overlap, failed queries)."""
    n = pos.shape[0]
    n_bad = 0
    n_fail = 0
    zero = (0.0, 0.0, 0.0)
    for i in prange(n):
        fx, fy, fz = mass[i] * gravity[0], mass[i] * gravity[1], mass[i] * gravity[2]
        tx = ty = tz = 0.0
        for k in range(row_start[i], row_start[i + 1]):
            touching, ratio, failed, fo, arm = _polyhedron_pair(
                k, i, pj[k], pos, vel, omega, quat, radius, size, shape, verts, vstart, nstart, nbr, rounding, fs,
                mom, f, tj, c, nrm, hint, gap, ov, cn, emod, kn_ks, mu, dt, tol)
            if failed:
                n_fail += 1
            if touching:
                if ratio > max_overlap:
                    n_bad += 1
                fx += fo[0]
                fy += fo[1]
                fz += fo[2]
                mx, my, mz = _moment(arm[0], arm[1], arm[2], fo, zero)
                tx += mx
                ty += my
                tz += mz
        for k in range(wall_start[i], wall_start[i + 1]):
            touching, ratio, fo, arm = _polyhedron_wall(
                k, i, pos, vel, omega, quat, size, shape, verts, vstart, nstart, nbr, rounding, ww, wfs, wmom, wf,
                wc, wkn, whint, wov, wall_point, wall_normal, wall_vel, wall_mu, emod, kn_ks, dt)
            if touching:  # same sums as the pair rows (Numba's parfor reductions refuse a shared helper here)
                if ratio > max_overlap:
                    n_bad += 1
                fx += fo[0]
                fy += fo[1]
                fz += fo[2]
                mx, my, mz = _moment(arm[0], arm[1], arm[2], fo, zero)
                tx += mx
                ty += my
                tz += mz
        force[i, 0], force[i, 1], force[i, 2] = fx, fy, fz
        torque[i, 0], torque[i, 1], torque[i, 2] = tx, ty, tz
    return n_bad, n_fail
