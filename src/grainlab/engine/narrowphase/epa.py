"""EPA (van den Bergen 2001) on D = B − A, on a fixed-capacity polytope: faces in a flat buffer with
free-slot reuse, visible region by flood fill from the closest face, horizon linked through per-vertex
start/end maps (a horizon that is not one simple loop is reported as a breakdown, never patched).

The phases of :func:`_epa` are inlined into it (``inline="always"``): one compiled function, whose polytope
arrays cross no call (each call would count references on them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainlab.engine.narrowphase.records import _INF, DEGENERATE, NOFACET, REL_GAP, Result
from grainlab.engine.narrowphase.simplex import _bary3, _perpendiculars, _plane
from grainlab.engine.narrowphase.support import _answer, _clamped, _lowest, _pick, _support_d, _to_body


@njit(cache=True, inline="always")
def _row(W, u):
    return (W[u, 0], W[u, 1], W[u, 2])


@njit(cache=True, inline="always")
def _face_hints(verts, pair, a0, a1, a2, b0, b1, b2, nx, ny, nz):
    """Climb starts for the support of D along n: of a face's vertices, A's lowest along n, B's highest."""
    dax, day, daz = _to_body(pair.RA, nx, ny, nz)
    dbx, dby, dbz = _to_body(pair.RB, nx, ny, nz)
    return _lowest(verts, a0, a1, a2, dax, day, daz), _lowest(verts, b0, b1, b2, -dbx, -dby, -dbz)


@njit(cache=True, inline="always")
def _hull_axes(W, nv, fx, fy, fz):
    """Directions to blow n = nv points up along: their count, the first edge e (unit for nv = 2), and the
    perpendiculars u, s of the segment (nv = 2) / the normal u of the triangle, along f first (nv = 3)."""
    if nv == 1:
        ndir = 6
    elif nv == 2:
        ndir = 4
    else:
        ndir = 2
    ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
    if nv == 2:
        el = math.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex / el, ey / el, ez / el
        ux, uy, uz, sx, sy, sz = _perpendiculars(ex, ey, ez)
    elif nv == 3:
        hx, hy, hz = W[2, 0] - W[0, 0], W[2, 1] - W[0, 1], W[2, 2] - W[0, 2]
        ux, uy, uz = ey * hz - ez * hy, ez * hx - ex * hz, ex * hy - ey * hx
        ul = math.sqrt(ux * ux + uy * uy + uz * uz)
        if ux * fx + uy * fy + uz * fz < 0.0:  # first along g: D's far side from a face found along −g
            ul = -ul
        ux, uy, uz = ux / ul, uy / ul, uz / ul
        sx = sy = sz = 0.0
    else:
        ux = uy = uz = sx = sy = sz = 0.0
    return ndir, ex, ey, ez, ux, uy, uz, sx, sy, sz


@njit(cache=True, inline="always")
def _blow_dir(nv, t, ux, uy, uz, sx, sy, sz):
    """Direction t of the blow-up of nv points: ±axes (nv = 1), ±u, ±s (nv = 2), ±u (nv = 3)."""
    if nv == 1:
        dx = 1.0 if t == 0 else (-1.0 if t == 1 else 0.0)
        dy = 1.0 if t == 2 else (-1.0 if t == 3 else 0.0)
        dz = 1.0 if t == 4 else (-1.0 if t == 5 else 0.0)
    elif nv == 2:
        sg = 1.0 if t % 2 == 0 else -1.0
        if t < 2:
            dx, dy, dz = sg * ux, sg * uy, sg * uz
        else:
            dx, dy, dz = sg * sx, sg * sy, sg * sz
    else:
        sg = 1.0 if t == 0 else -1.0
        dx, dy, dz = sg * ux, sg * uy, sg * uz
    return dx, dy, dz


@njit(cache=True, inline="always")
def _blow_up(verts, nstart, nbr, pair, W, VA, VB, nv, fx, fy, fz, ha, hb):
    """Blow the nv points of the polytope up to a tetrahedron: add the support farthest from their affine
    hull, until 4; False if D is flat there (no support beyond the rounding floor)."""
    far2 = (0.01 * (pair.si + pair.sj)) ** 2
    while nv < 4:
        bestd = -1.0
        bia = bib = -1
        bx = by = bz = 0.0
        ndir, ex, ey, ez, ux, uy, uz, sx, sy, sz = _hull_axes(W, nv, fx, fy, fz)
        for t in range(ndir):
            dx, dy, dz = _blow_dir(nv, t, ux, uy, uz, sx, sy, sz)
            qa, qb, qx, qy, qz = _support_d(verts, nstart, nbr, pair, dx, dy, dz, ha, hb)
            rx, ry, rz = qx - W[0, 0], qy - W[0, 1], qz - W[0, 2]
            if nv == 1:
                dd = rx * rx + ry * ry + rz * rz
            elif nv == 2:
                tt = rx * ex + ry * ey + rz * ez
                dd = rx * rx + ry * ry + rz * rz - tt * tt
            else:
                tt = rx * ux + ry * uy + rz * uz
                dd = tt * tt
            if dd > bestd:
                bestd, bia, bib, bx, by, bz = dd, qa, qb, qx, qy, qz
            if nv == 3 and bestd > far2:  # far enough from the plane: the other side is not needed
                break
        if not bestd > (pair.floor * pair.floor):
            return False
        W[nv, 0], W[nv, 1], W[nv, 2] = bx, by, bz
        VA[nv] = bia
        VB[nv] = bib
        nv += 1
    return True


@njit(cache=True, inline="always")
def _tetrahedron(W, VA, VB, FV, FN, FP, alive, vis, inv):
    """Orient the tetrahedron W[0:4] positively, then its four outward faces; False if it is flat."""
    ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
    hx, hy, hz = W[2, 0] - W[0, 0], W[2, 1] - W[0, 1], W[2, 2] - W[0, 2]
    kx, ky, kz = W[3, 0] - W[0, 0], W[3, 1] - W[0, 1], W[3, 2] - W[0, 2]
    vol = ex * (hy * kz - hz * ky) + ey * (hz * kx - hx * kz) + ez * (hx * ky - hy * kx)
    e2 = max(ex * ex + ey * ey + ez * ez, hx * hx + hy * hy + hz * hz, kx * kx + ky * ky + kz * kz)
    if not abs(vol) > DEGENERATE * e2 * math.sqrt(e2):
        return False
    if vol < 0.0:
        for a in range(3):
            W[0, a], W[1, a] = W[1, a], W[0, a]
        VA[0], VA[1] = VA[1], VA[0]
        VB[0], VB[1] = VB[1], VB[0]
    FV[0, 0], FV[0, 1], FV[0, 2] = 0, 2, 1
    FV[1, 0], FV[1, 1], FV[1, 2] = 0, 1, 3
    FV[2, 0], FV[2, 1], FV[2, 2] = 1, 2, 3
    FV[3, 0], FV[3, 1], FV[3, 2] = 0, 3, 2
    # neighbours across each edge of that layout (edge k = FV[f, k] → FV[f, k + 1])
    FN[0, 0], FN[0, 1], FN[0, 2] = 3, 2, 1
    FN[1, 0], FN[1, 1], FN[1, 2] = 0, 2, 3
    FN[2, 0], FN[2, 1], FN[2, 2] = 0, 3, 1
    FN[3, 0], FN[3, 1], FN[3, 2] = 1, 2, 0
    for f in range(4):
        alive[f] = 1
        vis[f] = 0
        inv[f] = 0
        nx, ny, nz, d, ok = _plane(_row(W, FV[f, 0]), _row(W, FV[f, 1]), _row(W, FV[f, 2]))
        if not ok:
            return False
        FP[f, 0], FP[f, 1], FP[f, 2], FP[f, 3] = nx, ny, nz, d
    return True


@njit(cache=True, inline="always")
def _horizon(W, FP, FV, FN, vis, inv, stack, HE, f, qx, qy, qz, epoch, floor, maxf):
    """The faces that see the new point q (flood fill from f, marked vis = epoch) and the horizon edges
    (u, v, face beyond) into HE. Returns (horizon edges, broken: HE overflowed)."""
    vis[f] = epoch
    top = 0
    stack[top] = f
    top += 1
    nh = 0
    while top > 0:
        top -= 1
        g = stack[top]
        for k in range(3):
            h = FN[g, k]
            if vis[h] == epoch:
                continue
            if inv[h] != epoch:
                u = FV[h, 0]
                if ((qx - W[u, 0]) * FP[h, 0] + (qy - W[u, 1]) * FP[h, 1] + (qz - W[u, 2]) * FP[h, 2]
                        > floor):
                    vis[h] = epoch
                    stack[top] = h
                    top += 1
                    continue
                inv[h] = epoch
            if nh == maxf:
                return nh, True
            HE[nh, 0] = FV[g, k]
            HE[nh, 1] = FV[g, (k + 1) % 3]
            HE[nh, 2] = h
            nh += 1
    return nh, False


@njit(cache=True, inline="always")
def _cone(W, FP, FV, FN, alive, vis, inv, HE, smap, stag, nh, p, epoch, free_head, nfh, maxf):
    """Replace the visible faces (vis = epoch) by the cone from the new vertex p over the nh horizon edges.
    Returns (free list head, face slots used, broken: not one simple loop, no slot or a flat face)."""
    # kill the visible faces (every slot marked with this epoch)
    for g in range(nfh):
        if alive[g] == 1 and vis[g] == epoch:
            alive[g] = 0
            FN[g, 0] = free_head
            free_head = g
    # new faces on the horizon edges
    for e in range(nh):
        u, v, h = HE[e, 0], HE[e, 1], HE[e, 2]
        if free_head >= 0:
            g = free_head
            free_head = FN[g, 0]
        elif nfh < maxf:
            g = nfh
            nfh += 1
        else:
            return free_head, nfh, True
        alive[g] = 1
        vis[g] = 0
        inv[g] = 0
        FV[g, 0], FV[g, 1], FV[g, 2] = u, v, p
        FN[g, 0] = h
        found = False
        for kk in range(3):
            if FV[h, kk] == v and FV[h, (kk + 1) % 3] == u:
                FN[h, kk] = g
                found = True
        if not found or stag[u] == epoch:  # not one simple loop
            return free_head, nfh, True
        stag[u] = epoch
        smap[u] = g
        pnx, pny, pnz, pd, ok = _plane(_row(W, u), _row(W, v), _row(W, p))
        if not ok:
            return free_head, nfh, True
        FP[g, 0], FP[g, 1], FP[g, 2], FP[g, 3] = pnx, pny, pnz, pd
    # link the fan: F = (u, v, p) meets the face starting at v across (v, p) and the one ending at u
    for e in range(nh):
        u, v = HE[e, 0], HE[e, 1]
        if stag[v] != epoch:
            return free_head, nfh, True
        g = smap[u]
        gn = smap[v]
        FN[g, 1] = gn
        FN[gn, 2] = g
    return free_head, nfh, False


@njit(cache=True, inline="always")
def _nearest_face(FP, alive, nfh):
    """The live face nearest the origin (signed offset: negative when the origin is beyond it), and its offset."""
    f = -1
    dmin = _INF
    for g in range(nfh):
        if alive[g] == 1 and FP[g, 3] < dmin:
            dmin = FP[g, 3]
            f = g
    return f, dmin


@njit(cache=True, inline="always")
def _expand(verts, nstart, nbr, pair, W, FP, VA, VB, FV, FN, alive, vis, inv, stack, HE, smap, stag, maxv, maxf,
            max_iter, ha, hb, iters):
    """EPA's iterations on the tetrahedron: expand the face nearest the origin by the support along its normal
    until the gap closes. Returns (status, face f, its vertices, normal and offset, face slots used, hints,
    iterations)."""
    tol, floor = pair.tol, pair.floor
    nv = 4
    nfh = 4  # high-water mark of face slots
    status = -1
    f = 0
    fu0, fu1, fu2, fnx, fny, fnz, fd = FV[0, 0], FV[0, 1], FV[0, 2], FP[0, 0], FP[0, 1], FP[0, 2], FP[0, 3]
    epoch = 0
    free_head = -1  # singly linked free list threaded through FN[f, 0] of dead faces
    for it in range(max_iter + 1):
        f, dmin = _nearest_face(FP, alive, nfh)
        nx, ny, nz = FP[f, 0], FP[f, 1], FP[f, 2]
        # the answer so far (kept apart: a broken expansion may overwrite the face's slot)
        fu0, fu1, fu2, fnx, fny, fnz, fd = FV[f, 0], FV[f, 1], FV[f, 2], nx, ny, nz, dmin
        if it == max_iter:
            break  # cap: f is the best estimate
        iters += 1
        # the face's own vertices support nearby directions: climb from the best of them
        sa, sb = _face_hints(verts, pair, VA[FV[f, 0]], VA[FV[f, 1]], VA[FV[f, 2]], VB[FV[f, 0]], VB[FV[f, 1]],
                             VB[FV[f, 2]], nx, ny, nz)
        qa, qb, qx, qy, qz = _support_d(verts, nstart, nbr, pair, nx, ny, nz, sa, sb)
        ha, hb = qa, qb
        gap = nx * qx + ny * qy + nz * qz - dmin
        eps = max(floor, min(tol, REL_GAP * abs(dmin)))
        if gap <= eps:
            status = 1
            break
        rep = False
        for v in range(nv):
            if VA[v] == qa and VB[v] == qb:
                rep = True
                break
        if rep:
            status = 1 if gap <= tol else -2
            break
        if nv == maxv:
            break
        p = nv
        W[p, 0], W[p, 1], W[p, 2] = qx, qy, qz
        VA[p] = qa
        VB[p] = qb
        nv += 1
        epoch += 1
        nh, broken = _horizon(W, FP, FV, FN, vis, inv, stack, HE, f, qx, qy, qz, epoch, floor, maxf)
        if not broken:
            free_head, nfh, broken = _cone(W, FP, FV, FN, alive, vis, inv, HE, smap, stag, nh, p, epoch, free_head,
                                           nfh, maxf)
        if broken:
            status = -2
            break
    return status, f, fu0, fu1, fu2, fnx, fny, fnz, fd, nfh, ha, hb, iters


@njit(cache=True, inline="always")
def _epa_answer(verts, pair, W, FP, VA, VB, FV, alive, nfh, status, f, fu0, fu1, fu2, nx, ny, nz, dmin, ha, hb,
                iters):
    """core_query's answer from face f (vertices fu, normal n, offset dmin): the origin's projection d·n on it,
    expressed on its vertices (or on a coplanar neighbour's that holds it)."""
    tol = pair.tol
    qx, qy, qz = dmin * nx, dmin * ny, dmin * nz
    la, lb, lc = _bary3(_row(W, fu0), _row(W, fu1), _row(W, fu2), qx, qy, qz)
    if min(la, lb, lc) < -1e-9 and status >= 0:
        # a coplanar neighbour (same plane within eps) may hold the projection
        eps = max(pair.floor, min(tol, REL_GAP * abs(dmin)))
        for g in range(nfh):
            if alive[g] == 1 and g != f and FP[g, 3] <= dmin + eps:
                ga, gb, gc = _bary3(_row(W, FV[g, 0]), _row(W, FV[g, 1]), _row(W, FV[g, 2]), qx, qy, qz)
                if min(ga, gb, gc) >= -1e-9 and FP[g, 0] * nx + FP[g, 1] * ny + FP[g, 2] * nz > 1.0 - 1e-9:
                    fu0, fu1, fu2 = FV[g, 0], FV[g, 1], FV[g, 2]
                    la, lb, lc = ga, gb, gc
                    break
    if min(la, lb, lc) < -1e-9:  # clamp (the witness relation then holds to the face's extent only)
        la, lb, lc = _clamped(la, lb, lc)
    dist = -dmin
    if status == 1 and abs(dist) <= tol:
        status = 2
    elif status == 1 and dist > tol:
        status = 0
    return _answer(verts, pair, status, dist, nx, ny, nz, la, lb, lc, (VA[fu0], VA[fu1], VA[fu2]),
                   (VB[fu0], VB[fu1], VB[fu2]), ha, hb, iters, NOFACET)


@njit(cache=True)
def _epa(verts, nstart, nbr, pair, S, hints, gx, gy, gz, max_iter, iters):
    """EPA from the n ≤ 4 points of the simplex S (blown up to a tetrahedron), climbs from ``hints``;
    returns core_query's answer (a :class:`Result`). (gx, gy, gz): a unit direction from A to B, the answer
    of an early failure and the side tried first in the blow-up; ``iters``: the iterations so far."""
    maxv = max_iter + 4
    maxf = 2 * maxv
    fbuf = np.empty(3 * maxv + 4 * maxf)  # two allocations in all (measured: ~55 ns each)
    W = fbuf[:3 * maxv].reshape((maxv, 3))  # vertices of the polytope (points of D)
    FP = fbuf[3 * maxv:].reshape((maxf, 4))  # face unit normal (outward) and offset
    ibuf = np.empty(2 * maxv + 2 * maxv + 3 * maxf + 3 * maxf + 4 * maxf + 3 * maxf, np.int64)
    VA = ibuf[0:maxv]
    VB = ibuf[maxv:2 * maxv]
    smap = ibuf[2 * maxv:3 * maxv]  # face whose horizon edge starts at vertex (valid when stag == epoch)
    stag = ibuf[3 * maxv:4 * maxv]
    o = 4 * maxv
    FV = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # vertices, counter-clockwise from outside
    o += 3 * maxf
    FN = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # neighbour across edge k = (FV[k], FV[k+1])
    o += 3 * maxf
    alive = ibuf[o:o + maxf]
    vis = ibuf[o + maxf:o + 2 * maxf]  # epoch when found visible
    inv = ibuf[o + 2 * maxf:o + 3 * maxf]  # epoch when found invisible
    stack = ibuf[o + 3 * maxf:o + 4 * maxf]
    o += 4 * maxf
    HE = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # horizon edges (u, v, face beyond)

    for k in range(S.n):
        q = _pick(k, S.p0, S.p1, S.p2, S.p3)
        W[k, 0], W[k, 1], W[k, 2] = q[0], q[1], q[2]
        VA[k] = _pick(k, S.ia0, S.ia1, S.ia2, S.ia3)
        VB[k] = _pick(k, S.ib0, S.ib1, S.ib2, S.ib3)

    # fallback answer for early failures: zero distance along the best direction known
    fx, fy, fz = gx, gy, gz
    if fx * fx + fy * fy + fz * fz == 0.0:
        fx, fy, fz = pair.cx, pair.cy, pair.cz
    fl = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fl == 0.0:
        fx, fy, fz, fl = 1.0, 0.0, 0.0, 1.0
    fx, fy, fz = fx / fl, fy / fl, fz / fl
    x, y, z = pair.xi
    ha, hb = hints.ha, hints.hb
    failed = Result(-2, 0.0, fx, fy, fz, x, y, z, x, y, z, ha, hb, iters, NOFACET)

    if not _blow_up(verts, nstart, nbr, pair, W, VA, VB, S.n, fx, fy, fz, ha, hb):
        return failed
    if not _tetrahedron(W, VA, VB, FV, FN, FP, alive, vis, inv):
        return failed
    for v in range(maxv):
        stag[v] = 0
    status, f, fu0, fu1, fu2, nx, ny, nz, dmin, nfh, ha, hb, iters = _expand(
        verts, nstart, nbr, pair, W, FP, VA, VB, FV, FN, alive, vis, inv, stack, HE, smap, stag, maxv, maxf, max_iter,
        ha, hb, iters)
    return _epa_answer(verts, pair, W, FP, VA, VB, FV, alive, nfh, status, f, fu0, fu1, fu2, nx, ny, nz, dmin, ha, hb,
                       iters)
