"""GJK (Gilbert, Johnson & Keerthi 1988) on D = B − A: v_{k+1} = closest point of conv(W ∪ {S_D(−v_k)}) to
the origin, with the exact closest-point sub-algorithm of :mod:`grainlab.engine.narrowphase.simplex`."""

from __future__ import annotations

import math

from numba import njit

from grainlab.engine.narrowphase.records import REL_GAP, GjkResult, Hints
from grainlab.engine.narrowphase.simplex import _closest, _keep, _repeated, _with
from grainlab.engine.narrowphase.support import _support_d


@njit(cache=True)
def _gjk(verts, nstart, nbr, pair, start, hints, max_iter):
    """GJK distance from the origin to D (points b − a relative to x_A), from the simplex ``start`` of n ≤ 3
    points (its slot 3 a copy of slot 2), climbs from ``hints``; see :class:`GjkResult`."""
    tol, floor = pair.tol, pair.floor
    r = _closest(start.n, start.p0, start.p1, start.p2, start.p3)
    S = _keep(start, r)
    l0, l1, l2, vx, vy, vz = r.l0, r.l1, r.l2, r.vx, r.vy, r.vz
    ha, hb = hints.ha, hints.hb
    status = -1
    iters = 0
    inside = False
    la, lb = -1, -1  # the support the last step dropped from its simplex (none yet)
    for it in range(max_iter):
        iters = it + 1
        vv = vx * vx + vy * vy + vz * vz
        if vv <= floor * floor:  # the origin is on the simplex (to rounding): touching or penetrating
            inside = True
            status = 0
            break
        ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, pair, -vx, -vy, -vz, ha, hb)
        ha, hb = ia, ib
        vlen = math.sqrt(vv)
        gap = (vv - (vx * wx + vy * wy + vz * wz)) / vlen  # |v| − (lower bound of the distance)
        eps = max(floor, min(tol, REL_GAP * vlen))
        if gap <= eps:
            status = 0
            break
        # repeated support point: in the simplex, or the one the last step dropped again (it would be re-added
        # and dropped until the cap)
        if _repeated(S, ia, ib) or (ia == la and ib == lb):
            status = 0 if gap <= tol else -2
            break
        T = _with(S, (wx, wy, wz), ia, ib)
        r = _closest(T.n, T.p0, T.p1, T.p2, T.p3)
        if r.m == 4:
            S = T
            inside = True
            status = 0
            break
        slot = T.n - 1  # the new point's slot in T
        kept = r.k0 == slot or r.k1 == slot or r.k2 == slot
        vnew = math.sqrt(r.vx * r.vx + r.vy * r.vy + r.vz * r.vz)
        # no progress: |v| grows by more than rounding, or the new point was dropped and |v| did not fall (a
        # smaller simplex may represent v slightly better, so a kept point at an equal |v| is progress); keep
        # the previous simplex
        if r.m == 0 or vnew > vlen + floor or (not kept and vnew >= vlen):
            status = 0 if gap <= tol else -2
            break
        la, lb = (-1, -1) if kept else (ia, ib)
        S = _keep(T, r)
        l0, l1, l2 = r.l0, r.l1, r.l2
        vx, vy, vz = r.vx, r.vy, r.vz
    return GjkResult(status, inside, S, (l0, l1, l2), (vx, vy, vz), Hints(ha, hb), iters)
