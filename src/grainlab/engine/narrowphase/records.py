"""Constants and named records of the narrow phase.

The records are ``typing.NamedTuple`` classes: Numba compiles them as plain tuples (a field read by name
costs what an index did) and types their fields without literals, so a record built from constants
(``Closest(0, -1, …)``) shares its callees' compiled versions with one built from variables.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

GJK_MAX_ITER = 128
EPA_MAX_ITER = 128
REL_GAP = 1e-9  # relative part of the convergence gap (normal accuracy when the gap test ends the loop)
FP_FLOOR = 1e-13  # rounding floor of any length test, times the pair's length scale
BAND = 1e-3  # warm start: core vertices within this × (s_i + s_j) of their supporting plane form the contact face
DEGENERATE = 1e-12  # a triangle (tetrahedron) is degenerate when its area (volume) is below this × edge² (edge³)
# a barycentric weight above −this is zero to rounding (about 50 ulps of 1); the projection it lets stand for
# the closest point is off the triangle by at most 1e-14 of an edge, which tilts v by < 1e-3 rad for |v| > 1e-11 L
WEIGHT_ROUNDING = 1e-14

_INF = 1e300
# the certified facet of the last answer (:class:`Result`.facet): vertex pairs of T and of the apex X, as
# (ia0, ia1, ia2, ia_X, ib0, ib1, ib2, ib_X); all −1: none (int64, as the cache's: one compiled type)
NOFACET = tuple(np.int64(-1) for _ in range(8))
FACET_COLS = 8  # hint columns [2, 10) of a pair row hold its facet (grainlab.engine.contacts)


class Pair(NamedTuple):
    """A query's pair: body i (A) and body j (B). [a0, a1), [b0, b1): the cores' vertex ranges in the shape
    table; RA, RB: rotation matrices (row-major 9-tuples); si, sj: sizes; (cx, cy, cz) = x_B − x_A; xi, xj:
    the positions; tol, floor: the length tolerance and the rounding floor (module docstring). The shape
    table's arrays (verts, nstart, nbr) go beside it: in a record, each function that reads them would count
    references on them (measured: 4 % of a warm query)."""
    a0: int
    a1: int
    b0: int
    b1: int
    RA: tuple
    RB: tuple
    si: float
    sj: float
    cx: float
    cy: float
    cz: float
    xi: tuple
    xj: tuple
    tol: float
    floor: float


class Simplex(NamedTuple):
    """n ≤ 4 points p of D (b − a relative to x_A, 3-tuples) and their vertex pairs (ia in A, ib in B);
    slots from n on are unused."""
    n: int
    p0: tuple
    p1: tuple
    p2: tuple
    p3: tuple
    ia0: int
    ia1: int
    ia2: int
    ia3: int
    ib0: int
    ib1: int
    ib2: int
    ib3: int


class Hints(NamedTuple):
    """Support hints: where the next climbs in A and in B start."""
    ha: int
    hb: int


class Closest(NamedTuple):
    """Closest point of a simplex to the origin: the m ≤ 3 vertices kept (their slots k, −1 unused, and
    barycentric weights l) and the point v; m = 4: the origin is inside the tetrahedron (v = 0)."""
    m: int
    k0: int
    k1: int
    k2: int
    l0: float
    l1: float
    l2: float
    vx: float
    vy: float
    vz: float


class GjkResult(NamedTuple):
    """GJK's end: status 0 converged / −1 cap / −2 breakdown; inside: the origin is in the simplex
    (tetrahedron, or on it to rounding), to be handed to EPA; the simplex, the barycentric weights l (3-tuple)
    of its closest point v (3-tuple), the last support's hints, the supports taken."""
    status: int
    inside: bool
    simplex: Simplex
    l: tuple
    v: tuple
    hints: Hints
    iters: int


class Result(NamedTuple):
    """core_query's answer: n unit from A to B, p_a, p_b world witness points on the two core boundaries with
    p_b − p_a = dist·n, (ha, hb) the support hints to cache, iters the GJK + EPA iterations, ``facet`` the
    certified facet to cache (:data:`NOFACET` unless the certified facet path gave the answer)."""
    status: int
    dist: float
    nx: float
    ny: float
    nz: float
    pax: float
    pay: float
    paz: float
    pbx: float
    pby: float
    pbz: float
    ha: int
    hb: int
    iters: int
    facet: tuple


class Facet(NamedTuple):
    """The certified facet path's end: code 1 = certified, ``result`` is core_query's answer; 2 = not
    certified, the tetrahedron ``tet`` (T, X) of points of D seeds EPA, with ``hints``; 0 = nothing usable
    (the general path). ``iters``: the iterations so far, its GJK's included."""
    code: int
    result: Result
    tet: Simplex
    hints: Hints
    iters: int
