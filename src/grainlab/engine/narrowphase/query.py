"""The queries: ``core_query`` (signed distance of the cores, normal, witness points) and
``core_query_capped``; the pair's setup and the paths between GJK, EPA and the certified facet."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from grainlab.engine import quaternion
from grainlab.engine.narrowphase.epa import _epa
from grainlab.engine.narrowphase.gjk import _gjk
from grainlab.engine.narrowphase.records import (BAND, EPA_MAX_ITER, FP_FLOOR, GJK_MAX_ITER, NOFACET, Hints, Pair,
                                                 Result, Simplex)
from grainlab.engine.narrowphase.simplex import _with
from grainlab.engine.narrowphase.support import _far_point, _support_d, _witness
from grainlab.engine.narrowphase.warm import _certified_facet, _contact_face, _recertified


def _borrowed(arr):
    """A view of ``arr`` that holds no reference (null meminfo), so that handing it to the helpers costs no
    atomic reference counting (measured: a third of a warm query's time, with the arrays passed as they
    are). Valid while the caller holds ``arr``: core_query's arguments, for the duration of the query. In
    pure Python (NUMBA_DISABLE_JIT) the array itself."""
    return arr


@intrinsic
def _null_meminfo_view(typingctx, arr):
    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        cgutils.copy_struct(dst, src)
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        return dst._getvalue()

    return arr(arr), codegen


@overload(_borrowed)
def _borrowed_jit(arr):
    if isinstance(arr, types.Array):
        return lambda arr: _null_meminfo_view(arr)
    return None


@njit(cache=True, inline="always")
def _pair(vstart, pos, quat, i, si, ki, j, sj, kj, tol):
    """The :class:`Pair` of bodies i (A) and j (B)."""
    a0, a1 = vstart[ki], vstart[ki + 1]
    b0, b1 = vstart[kj], vstart[kj + 1]
    RA = quaternion.matrix(quat, i)
    RB = quaternion.matrix(quat, j)
    cx, cy, cz = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
    scale = si + sj + max(abs(cx), abs(cy), abs(cz))
    floor = FP_FLOOR * scale
    return Pair(a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, (pos[i, 0], pos[i, 1], pos[i, 2]),
                (pos[j, 0], pos[j, 1], pos[j, 2]), max(tol, floor), floor)


@njit(cache=True)
def core_query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol):
    """Signed distance of the cores of bodies i (A) and j (B); see the module docstring.

    Returns a :class:`Result` (status, dist, nx, ny, nz, pax, pay, paz, pbx, pby, pbz, ha, hb, iters, facet): n
    unit from A to B, p_a, p_b world witness points on the two core boundaries with p_b − p_a = dist·n, (ha, hb)
    the support hints to cache, iters the GJK + EPA iterations, facet the certified facet to cache."""
    return _core(verts, vstart, nstart, nbr, pos, quat, np.int64(i), si, np.int64(ki), np.int64(j), sj, np.int64(kj),
                 gx, gy, gz, np.int64(ha), np.int64(hb), tol, np.int64(GJK_MAX_ITER), np.int64(EPA_MAX_ITER))


@njit(cache=True, inline="always")
def core_query_cached(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, facet, tol):
    """``core_query`` that first tries the facet of the pair's last certified answer (``facet``: its
    Result.facet; :data:`NOFACET` for none), certified again at the new poses (warm.``_recertified``).
    Inlined into its caller, with borrowed arrays, so that the common case (the facet certified again)
    costs no reference counting and no call into the general query."""
    if facet[0] >= 0:
        pair = _pair(vstart, pos, quat, i, si, ki, j, sj, kj, tol)
        c = _recertified(_borrowed(verts), _borrowed(nstart), _borrowed(nbr), pair, facet, 0)
        if c.code == 1:
            return c.result
    return _core(verts, vstart, nstart, nbr, pos, quat, np.int64(i), si, np.int64(ki), np.int64(j), sj, np.int64(kj),
                 gx, gy, gz, np.int64(ha), np.int64(hb), tol, np.int64(GJK_MAX_ITER), np.int64(EPA_MAX_ITER))


@njit(cache=True)
def core_query_capped(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol,
                      gjk_max_iter, epa_max_iter):
    """``core_query`` with explicit iteration caps (GJK supports per GJK run, EPA added vertices)."""
    return _core(verts, vstart, nstart, nbr, pos, quat, np.int64(i), si, np.int64(ki), np.int64(j), sj, np.int64(kj),
                 gx, gy, gz, np.int64(ha), np.int64(hb), tol, np.int64(gjk_max_iter), np.int64(epa_max_iter))


@njit(cache=True)
def _core(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol, gjk_max_iter,
          epa_max_iter):
    """The three entries' one compiled body. They pass the integers as int64 (a prange index is unsigned, a
    constant a literal; np.int64 casts, not as literal constants), so that whatever their callers' types
    this compiles once."""
    verts, vstart, nstart, nbr, pos, quat = (_borrowed(verts), _borrowed(vstart), _borrowed(nstart), _borrowed(nbr),
                                             _borrowed(pos), _borrowed(quat))
    pair = _pair(vstart, pos, quat, i, si, ki, j, sj, kj, tol)
    return _query(verts, nstart, nbr, pair, gx, gy, gz, ha, hb, gjk_max_iter, epa_max_iter)


@njit(cache=True, inline="always")
def _direction(gx, gy, gz, cx, cy, cz):
    """The initial direction (A → B), unit: the warm normal, else the centre difference, else x."""
    if gx * gx + gy * gy + gz * gz == 0.0 or not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)):
        gx, gy, gz = cx, cy, cz
        if gx * gx + gy * gy + gz * gz == 0.0:
            gx, gy, gz = 1.0, 0.0, 0.0
    gl = math.sqrt(gx * gx + gy * gy + gz * gz)
    return gx / gl, gy / gl, gz / gl


@njit(cache=True, inline="always")
def _query(verts, nstart, nbr, pair, gx, gy, gz, ha, hb, gjk_max_iter, epa_max_iter):
    """core_query on the pair, from the warm normal g (zero: cold) and the hints."""
    gx_, gy_, gz_ = _direction(gx, gy, gz, pair.cx, pair.cy, pair.cz)
    ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, pair, -gx_, -gy_, -gz_, ha, hb)
    iters = 1
    w = (wx, wy, wz)
    start = Simplex(1, w, w, w, w, ia, ia, ia, ia, ib, ib, ib, ib)
    if gx * gx + gy * gy + gz * gz > 0.0:
        # warm: D's contact face next to the hints, facing the origin along −g
        ok, face = _contact_face(verts, nstart, nbr, pair, gx_, gy_, gz_, ia, ib, BAND * (pair.si + pair.sj))
        ovg = -(wx * gx_ + wy * gy_ + wz * gz_)  # overlap of the cores along g
        if ok and epa_max_iter > 0 and ovg > 0.0:
            # the cores still overlap along the previous normal: the facet of D there, certified (or else the
            # tetrahedron it makes with D's far side seeds EPA)
            done, e = _warm_penetration(verts, nstart, nbr, pair, gx_, gy_, gz_, ovg, face, ia, ib, iters,
                                        gjk_max_iter, epa_max_iter)
            if done:
                return e
            iters = e.iters  # separated after all, or a failure: the general path
        elif ok:  # separated along g: GJK from that face (the closest feature, if it persists)
            start = face
    r = _gjk(verts, nstart, nbr, pair, start, Hints(ia, ib), gjk_max_iter)
    iters += r.iters
    if r.inside:
        return _epa(verts, nstart, nbr, pair, r.simplex, r.hints, gx_, gy_, gz_, epa_max_iter, iters)
    return _separated(verts, pair, r, gx_, gy_, gz_, iters)


@njit(cache=True, inline="always")
def _warm_penetration(verts, nstart, nbr, pair, gx, gy, gz, ov, face, ia, ib, iters, gjk_max_iter, epa_max_iter):
    """The certified facet path, else EPA from its tetrahedron (or from the contact face and a far point of D).
    Returns (done, answer): done = False when the pair is separated after all or EPA failed (the general path
    follows; ``answer.iters``: the iterations so far)."""
    c = _certified_facet(verts, nstart, nbr, pair, gx, gy, gz, ov, face, iters, gjk_max_iter)
    if c.code == 1:
        return True, c.result
    if c.code == 2:
        tet, hints = c.tet, c.hints
    else:
        fa, fb, ex, ey, ez = _far_point(verts, pair, gx, gy, gz)
        tet, hints = _with(face, (ex, ey, ez), fa, fb), Hints(ia, ib)
    e = _epa(verts, nstart, nbr, pair, tet, hints, gx, gy, gz, epa_max_iter, c.iters)
    return e.status >= 0 and e.dist <= pair.floor, e


@njit(cache=True, inline="always")
def _separated(verts, pair, r, gx, gy, gz, iters):
    """core_query's answer from GJK's closest point v (r): witness points from its barycentric weights on the
    simplex; the normal along v, else (a failed run only: converged ones go to EPA at |v| ≤ floor) g."""
    S = r.simplex
    l0, l1, l2 = r.l
    pax, pay, paz, pbx, pby, pbz, ha, hb = _witness(verts, pair, S.n, l0, l1, l2, (S.ia0, S.ia1, S.ia2),
                                                    (S.ib0, S.ib1, S.ib2), S.ia0, S.ib0)
    vx, vy, vz = r.v
    dist = math.sqrt(vx * vx + vy * vy + vz * vz)
    status = r.status
    if status == 0 and dist <= pair.tol:
        status = 2
    if dist > 0.0:
        nx, ny, nz = vx / dist, vy / dist, vz / dist
    else:
        nx, ny, nz = gx, gy, gz
    xi, xj = pair.xi, pair.xj
    return Result(status, dist, nx, ny, nz, xi[0] + pax, xi[1] + pay, xi[2] + paz, xj[0] + pbx, xj[1] + pby,
                  xj[2] + pbz, S.ia0, S.ib0, iters, NOFACET)
