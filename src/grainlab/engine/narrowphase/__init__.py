"""Narrow phase on the convex cores: signed distance, normal and witness points of two polyhedra.

The rounded body is its core swept by a sphere (Eq. 1: d_p = d_s − d_r1 − d_r2), so the contact needs
only the *signed distance of the cores* d_s, its normal and witness points. Everything works on the
Minkowski difference D = B − A (B = body j, A = body i) through its support mapping
S_D(d) = S_B(d) − S_A(−d); ``d_s`` is the distance from the origin to D when the origin is outside, and
minus the distance from the origin to ∂D when it is inside.

Algorithms
----------
* ``support`` — hill-climbing (steepest ascent) over the hull's vertex adjacency from a hint; on a
  convex polytope a vertex none of whose neighbours is better is a global maximum (the polytope lies in
  the cone of its edges at that vertex). Ties: only a strictly better neighbour moves the climb, and the
  first best neighbour in CSR order (sorted indices) wins, so the result is a deterministic function of
  (direction, hint); any vertex it returns maximises v·d to rounding.
* Separated cores — GJK (Gilbert, Johnson & Keerthi 1988) with an exact closest-point sub-algorithm on
  segment / triangle / tetrahedron in barycentric (signed area / volume) form, computed from vertex
  differences; degenerate (collinear, coplanar) simplices fall back to the best of their sub-faces, a
  triangle's face region takes the origin's projection on its plane (so the normal direction stays exact
  when the distance is tiny). Iterates v_{k+1} = closest point of conv(W ∪ {S_D(−v_k)}) to the origin.
* Penetrating (or touching) cores — EPA (van den Bergen 2001) seeded by GJK's final simplex (blown up to
  a tetrahedron by supports along axes / perpendiculars if GJK ended on a point, segment or triangle),
  on a fixed-capacity polytope: faces in a flat buffer with free-slot reuse, visible region by flood fill
  from the closest face, horizon linked through per-vertex start/end maps (a horizon that is not one
  simple loop is reported as a breakdown, never patched).

Termination and status (``tol`` is the caller's length tolerance; ε = max(fp floor, min(tol, 1e-9·|d|)),
the fp floor being 1e-13 × the pair's length scale s_i + s_j + |x_j − x_i|):

* converged when the duality gap (upper − lower bound of the distance; GJK: |v| − v·w/|v|, EPA: h_D(n) −
  face distance) is ≤ ε. The relative part keeps the normal accurate (angle ≲ √(2·1e-9)) when the gap
  criterion, not the finite convergence on a polytope, ends the iteration;
* a repeated support point (a vertex already in the simplex / polytope) or no progress (|v| grows by more
  than the fp floor) ends the iteration: converged if the gap is ≤ tol, else status −2 (numerical
  breakdown);
* iteration caps: GJK ``GJK_MAX_ITER`` = 128 supports, EPA ``EPA_MAX_ITER`` = 128 added vertices (its
  buffer capacity: 132 vertices, 264 faces) → status −1 with the best estimate so far.

GJK hands over to EPA when the origin is in its tetrahedron or on its simplex to rounding (|v| ≤ fp floor):
GJK goes on for separations below ``tol``, so that a touching pair still gets the exact normal. Status: 0
separated & converged, 1 penetrating & converged, 2 touching (|d_s| ≤ tol, the normal still valid), −1
iteration cap, −2 no progress / degenerate. Failures still return the best estimate.

Warm start (g = the previous normal, ha / hb = the previous support vertices)
--------------------------------------------------------------------------------
* every climb starts from the last support found (the first from the hints; EPA's from the best vertex
  of the face expanded), so successive supports along nearby directions cost a step or two;
* the first support is S_D(−g), then D's contact face facing the origin along −g is looked up next to it:
  pairs b − a of the core vertices within ``BAND`` × (s_i + s_j) of their supporting planes along ±g
  (the support vertices and their neighbours, at most 3 per core), and of their triangles the one whose
  projection along g holds the origin (else the nearest);
* separated along g: GJK starts from that triangle (a persisting vertex–face or edge–edge contact: 2-3
  supports instead of ~11);
* overlapping along g (a persisting penetration): the certified facet path below; where it cannot
  certify, EPA starts from its tetrahedron (or from that triangle and a far point of D), skipping GJK.
  EPA does not need the origin inside its start: the face of smallest signed distance is expanded first,
  and a converged non-negative depth means the origin is inside the polytope, so the answer is certified
  exactly as from GJK's tetrahedron. If that EPA ends separated or fails, the general path (GJK, then EPA)
  runs. No seed decides the answer: each is only a starting point;
* a cold query (g = 0) uses the centre difference; hints outside the template (or −1) are ignored.

Warm penetration: the certified facet path
------------------------------------------
With the paper's relative rounding (1e-4) the cores penetrate in almost every contact, and a persisting
contact keeps its facet of D from one step to the next. With m the outward normal of D's facet nearest the
origin and the origin inside D, the depth is dist(0, ∂D) = min_u h_D(u) (h_D the support function), so

* upper bound: h_D(u) for any unit u;
* lower bound: the origin's distance to the boundary of any polytope P ⊂ D that contains it (its smallest
  face offset) — P = conv(points of D), EPA's polytope being one such P.

Steps (``_certified_facet``): (1) pull B apart along g by t = ov + s_i + s_j (ov = the overlap of the
cores along g, from the first support), so that the origin lies outside D_t = D + t·g; (2) GJK on D_t from
the contact face: its closest point is the foot of −t·g on D's facet next to the origin's projection (t
larger than the facets keeps GJK's directions within a few degrees of g, so its supports stay next to the
contact); GJK must end converged on a triangle T of D's boundary, giving the normal m = −v̂ and, from its
last support along m, upper = h_D(m); (3) P = conv(T, X) with X a point of D far along −m (B's and A's
best of 8 spread vertices along ±g, no climb): lower = min(offset of T, offsets of the three faces through
T's edges and X). An edge–edge facet of D is a parallelogram {a, a'} × {b, b'} of which T is half; then P
is the pyramid on the whole parallelogram (its diagonal is no edge of D). (4) Certified when
upper − lower ≤ ε (ε as EPA's): the answer is T's offset p ∈ [lower, upper] and normal −(T's normal), the
witness points from the origin's projection on T — the very criterion that ends EPA (EPA's last face and
its support), so the result is as exact as EPA's, and deterministic. It is the *global* minimum: no
direction of D is closer than lower (P ⊂ D contains the ball of radius lower about the origin), whatever
the warm start — a warm normal pointing at a merely local minimum (another facet of D, closer to the origin
elsewhere) cannot pass, since then lower ≤ depth < p ≤ upper by more than ε. Where it does not pass (the
contact within about the depth of an edge or vertex of D, where the adjacent facets may be the nearest;
GJK ending on an edge or vertex; a failure), EPA runs from P's tetrahedron, which already holds the
facet; nothing is returned without EPA's certificate or this one. Measured on a 1 000-grain Toyoura packing
(benchmarks/narrowphase_packing.py): ~97 % of the warm penetrating queries are certified, at ~2.5
supports each, with no allocation.

The cached facet (``core_query_cached``)
----------------------------------------
A certified answer carries its facet (``Result.facet``: the vertex pairs of T and of the apex X; EPA's and
GJK's answers carry none, :data:`NOFACET`). The contact store keeps it beside the support hints, and the
next step's query first rebuilds T and X from those vertex pairs at the new poses, takes T's plane, one
support of D along its normal (climbs from T's first vertex pair) for the upper bound, and the same
certificate (``warm._recertified``, ``warm._certify``): no contact-face search, no GJK. Only when that fails
(the contact moved to another facet of D, or came within its depth of an edge of it) does the warm path
above run. The vertex pairs are only a seed, the certificate is computed afresh: a stale, foreign or
out-of-range facet gives an answer certified to the same tolerance as core_query's. Measured on the 1 000-grain bench packing
(benchmarks/narrowphase_packing.py, one thread): 3 181 of 3 403 penetrating queries answered from their
facet, 0.61 µs per penetrating query against 1.30 µs without the facet, the same depths to 2e-16·L.

Modules: ``records`` (constants, named records), ``support`` (support mapping, points of D, witness points),
``simplex`` (closest point of a segment / triangle / tetrahedron), ``gjk``, ``epa``, ``warm`` (contact face,
certified facet path, cached facet), ``query`` (``core_query``, ``core_query_cached``, ``core_query_capped``).

Memory: the separated path, the warm seeding and the certified facet path allocate nothing (scalars and
tuples only); EPA allocates two buffers (float64 [3·132 + 4·264], int64 [4·132 + 13·264]) per call —
measured at ~55 ns each, about 1-2 % of a cold penetrating query.
"""

from __future__ import annotations

from grainlab.engine.narrowphase.epa import _epa
from grainlab.engine.narrowphase.gjk import _gjk
from grainlab.engine.narrowphase.query import _pair, core_query, core_query_cached, core_query_capped
from grainlab.engine.narrowphase.records import (BAND, DEGENERATE, EPA_MAX_ITER, FP_FLOOR, GJK_MAX_ITER, NOFACET,
                                                 REL_GAP, Closest, Facet, GjkResult, Hints, Pair, Result, Simplex)
from grainlab.engine.narrowphase.support import _support_d, support
from grainlab.engine.narrowphase.warm import _certified_facet, _contact_face, _recertified

__all__ = ["BAND", "DEGENERATE", "EPA_MAX_ITER", "FP_FLOOR", "GJK_MAX_ITER", "NOFACET", "REL_GAP", "Closest", "Facet",
           "GjkResult", "Hints", "Pair", "Result", "Simplex", "core_query", "core_query_cached", "core_query_capped",
           "support", "_certified_facet", "_contact_face", "_epa", "_gjk", "_pair", "_recertified", "_support_d"]
