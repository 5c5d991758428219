"""Narrow phase on the cores (grainlab.engine.narrowphase) against coal's GJK/EPA, exact constructions and brute force.

Tolerances (L = min(s_i, s_j), the smaller body's scale; templates are about unit size):

* distance / depth within 1e-6·L of the oracle (the brief's figure; both codes converge far tighter, the
  observed error is ~1e-15·L: the figure leaves room for coal's own convergence, set to 1e-12 absolute);
* normals within 1e-3 rad where the normal is unique. Separated cores: the closest point of D = B − A to
  the origin is unique, so the normal always is and is always checked. Penetrating cores: the minimum of
  the overlap along u over unit u can be tied between distinct directions (coincident identical shapes,
  where u and −u tie; cores touching at an edge or vertex of D, where the whole normal cone ties). Where
  our normal and coal's differ by more than 1e-3 rad, an exact brute force decides (the overlap along every
  facet normal of D, found on the Gauss maps): our normal must attain the depth, and if the minimisers
  (overlap within 1e-6·L of the minimum) lie within 2e-3 rad of each other the normal is unique and ours
  must be within 1e-3 rad of them; otherwise it is a tie. Ties are counted: only in the touching, deep and
  coincident classes. Below |d| = 1e-11·L (FP_TOUCH) the cores touch to rounding and the same rule applies
  to separated pairs too (the normal of a contact at an edge or vertex of D is any in its normal cone);
* witness relation p_b − p_a = dist·n within 1e-10·L (the caller's tol), and both witness points on their
  core's boundary: on the supporting plane along n (A: max n·a, B: min n·b) and inside the hull, 1e-9·L
  (a few hundred ulps of the coordinates, which reach 20·L in the sizes class).

The oracle works in coordinates relative to body i and divided by L, so its tolerances are size-free.

Cases (576 seeded pairs, each also queried a DEM step later, cold and warm from its answer): separated
(1e-4…2 L), touching (|d| ≤ 1e-9 L: generic, and exact face–face / edge–edge / vertex–face), overlapping
(1e-4…0.1 L), deep (centres within 0.2), coincident identical shapes, exact face–face, edge–edge and
vertex–face constructions at ±δ (the exact distance and normal are known for δ ≥ 0; small-shape depths
are also checked against brute force), elongated 200-vertex shapes (aspect 4 and 2.3), and sizes from
1e-3 to 1e3 at positions ~10 sizes from the origin. Plus hand-made cube cases (coplanar triangles, exact
support ties, collinear / coplanar GJK simplices, the origin on a face of D), support() against the
brute-force argmax, the iteration caps, bad inputs, and the no-allocation property of the separated path.

The warm certified facet path (narrowphase docstring): taken on persisting facet contacts (exact face,
edge–edge at the crossing point of the edges, i.e. on the diagonal of D's parallelogram facet, and
vertex–face constructions), its answers against the oracle; a warm normal at a merely local minimum of the
depth (another facet of D) is rejected by the certificate and the global depth returned; warm starts from
arbitrary normals and hints give the cold answer; certified queries allocate nothing and are bit-for-bit
repeatable.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from grainlab.engine.narrowphase import (BAND, EPA_MAX_ITER, GJK_MAX_ITER, _certified_facet, _contact_face, _pair,
                                         _support_d, core_query, core_query_cached, core_query_capped, support)
from grainlab.shapes.table import ShapeTable, hull

coal = pytest.importorskip("coal")

Template = namedtuple("Template", "verts tris rounding volume inertia name")

DIST_TOL = 1e-6
ANG_TOL = 1e-3
WIT_TOL = 1e-10
BND_TOL = 1e-9
TOL = 1e-10  # what the interaction loop passes, times L
FP_TOUCH = 1e-11  # |d| below this × L: an exact contact to rounding (coordinates carry ~1e-16·20·L), where
#                   the normal is unique only for a face of D (else any direction of the feature's normal cone)


# -- shapes ----------------------------------------------------------------------------------------------------

def _ellipsoid(rng, n, axes):
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    return p * np.asarray(axes)


def _template(points, name):
    v, t = hull(points)
    return Template(v, t, 0.1, 4.18879, np.ones(3), name)


SMALL, MEDIUM, ELONG, ELONG2, CUBE, FEW = range(6)


@pytest.fixture(scope="module")
def table():
    rng = np.random.default_rng(2021)
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 0.8
    shapes = [
        _template(_ellipsoid(rng, 14, (1.0, 0.9, 0.8)), "small-14"),
        _template(_ellipsoid(rng, 60, (1.59, 1.0, 0.8)), "medium-60"),
        _template(_ellipsoid(rng, 200, (4.0, 1.0, 0.7)), "elongated-200"),
        _template(_ellipsoid(rng, 200, (2.3, 1.2, 1.0)), "elongated2-200"),
        _template(cube, "cube"),  # coplanar triangles, exact support ties, collinear GJK simplices
        _template(_ellipsoid(rng, 8, (1.2, 1.0, 0.6)), "few-8"),
    ]
    tab = ShapeTable.of(shapes)
    assert tab.vstart[ELONG + 1] - tab.vstart[ELONG] == 200
    return tab


def _local(tab, k):
    v = tab.verts[tab.vstart[k]:tab.vstart[k + 1]]
    t = tab.tris[tab.tstart[k]:tab.tstart[k + 1]] - tab.vstart[k]
    return v, t


def _quat(rot):
    x, y, z, w = rot.as_quat()
    return np.array([w, x, y, z])


def _align(a, b, spin):
    """Rotation taking unit a to unit b, then spun by ``spin`` about b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    ax = np.cross(a, b)
    s, c = np.linalg.norm(ax), float(a @ b)
    if s < 1e-12:
        if c > 0:
            r0 = Rotation.identity()
        else:
            perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
            r0 = Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp))
    else:
        r0 = Rotation.from_rotvec(ax / s * np.arctan2(s, c))
    return Rotation.from_rotvec(spin * b) * r0


def _face_normals(v, t):
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    return n / np.linalg.norm(n, axis=1)[:, None]


# -- a case: two bodies; world vertex sets; oracle -------------------------------------------------------------

Case = namedtuple("Case", "cls ki kj xa qa sa xb qb sb exact_dist exact_n")


def _world(tab, k, x, q, s):
    v, _ = _local(tab, k)
    return x + s * Rotation.from_quat([q[1], q[2], q[3], q[0]]).apply(v)


def _query(tab, c, g=(0.0, 0.0, 0.0), ha=-1, hb=-1):
    pos = np.array([c.xa, c.xb], float)
    quat = np.array([c.qa, c.qb], float)
    L = min(c.sa, c.sb)
    return core_query(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, 0, c.sa, c.ki, 1, c.sb, c.kj,
                      g[0], g[1], g[2], ha, hb, TOL * L)


def _coal_convex(v, t):
    pv = coal.StdVec_Vec3s()
    pv.extend([np.asarray(x, float) for x in v])
    tv = coal.StdVec_Triangle()
    tv.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in t])
    return coal.Convex(pv, tv)


def _tight(req):
    """coal's GJK with the absolute duality-gap criterion at 1e-12 (in units of L): with its default
    (relative) criterion at tolerances below 1e-10, coal's GJK reports d = 0 for some separated pairs."""
    req.gjk_convergence_criterion = coal.GJKConvergenceCriterion.DualityGap
    req.gjk_convergence_criterion_type = coal.GJKConvergenceCriterionType.Absolute
    req.gjk_tolerance = req.epa_tolerance = 1e-12
    req.gjk_max_iterations = req.epa_max_iterations = 10000


def _oracle(tab, c):
    """coal's signed distance, normal (i → j) and witness points, computed relative to x_i in units of L."""
    L = min(c.sa, c.sb)
    va, ta = _local(tab, c.ki)
    vb, tb = _local(tab, c.kj)
    A = _coal_convex(va * (c.sa / L), ta)
    B = _coal_convex(vb * (c.sb / L), tb)
    rot = lambda q: Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # noqa: E731
    TA = coal.Transform3s(rot(c.qa), np.zeros(3))
    TB = coal.Transform3s(rot(c.qb), (np.asarray(c.xb) - np.asarray(c.xa)) / L)
    # coal.distance with signed distance (GJK, then EPA when the cores overlap) ...
    req = coal.DistanceRequest()
    _tight(req)
    req.enable_signed_distance = True
    res = coal.DistanceResult()
    d = coal.distance(A, TA, B, TB, req, res)
    n, pa, pb = np.array(res.normal), res.getNearestPoint1(), res.getNearestPoint2()
    if d < 0:  # ... and, for overlapping cores, coal.collide's contact (EPA), which must agree
        creq = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, 1)
        _tight(creq)
        cres = coal.CollisionResult()
        assert coal.collide(A, TA, B, TB, creq, cres)
        ct = cres.getContact(0)
        assert abs(ct.penetration_depth - d) <= 1e-9, "the two coal queries disagree"
        d, n, pa, pb = ct.penetration_depth, np.array(ct.normal), ct.getNearestPoint1(), ct.getNearestPoint2()
    return d * L, n / np.linalg.norm(n), np.asarray(c.xa) + np.asarray(pa) * L, np.asarray(c.xa) + np.asarray(pb) * L


def _overlap_along(Aw, Bw, u):
    """Overlap of the projections of A and B along u (u from A to B); the depth is its minimum over u."""
    return (Aw @ u).max() - (Bw @ u).min()


def _edges(t):
    """Hull edges (vertex pairs) with their two adjacent triangles."""
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    f = np.tile(np.arange(len(t)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, f = key[order], f[order]
    assert np.all(key[0::2] == key[1::2])  # closed mesh: each edge twice
    return key[0::2], f[0::2], f[1::2]


def _mtv_axes(Aw, Bw, ta, tb):
    """Exact penetration depth of two polytopes by brute force, and the candidate axes with their overlap.

    The depth is min over unit u of the overlap along u, attained at a facet normal of D = B ⊕ (−A): a face
    normal of A or of B, or the cross product of an edge of A and an edge of B whose arcs on the Gauss map
    (of A and of −A's... i.e. of B and −A) cross. Every candidate is evaluated with both signs."""
    na, nb = _face_normals(Aw, ta), _face_normals(Bw, tb)
    ea, fa1, fa2 = _edges(ta)
    eb, fb1, fb2 = _edges(tb)
    # Gauss-map arcs: A's edge between −na[f1] and −na[f2] (faces of −A), B's between nb[g1] and nb[g2]
    A1, A2 = -na[fa1][:, None, :], -na[fa2][:, None, :]
    B1, B2 = nb[fb1][None, :, :], nb[fb2][None, :, :]
    nA = np.cross(A1, A2)
    nB = np.cross(B1, B2)
    cba = np.einsum("ijk,ijk->ij", B1, nA)
    dba = np.einsum("ijk,ijk->ij", B2, nA)
    adc = np.einsum("ijk,ijk->ij", A1, nB)
    bdc = np.einsum("ijk,ijk->ij", A2, nB)
    cross = (cba * dba < 0) & (adc * bdc < 0) & (cba * bdc > 0)
    ia, ib = np.nonzero(cross)
    u = np.cross(Aw[ea[ia, 1]] - Aw[ea[ia, 0]], Bw[eb[ib, 1]] - Bw[eb[ib, 0]])
    ln = np.linalg.norm(u, axis=1)
    u = u[ln > 0] / ln[ln > 0][:, None]
    axes = np.concatenate([na, nb, u])
    axes = np.concatenate([axes, -axes])
    ov = (Aw @ axes.T).max(axis=0) - (Bw @ axes.T).min(axis=0)
    return ov.min(), axes, ov


def _sat_depth(Aw, Bw, ta, tb):
    return _mtv_axes(Aw, Bw, ta, tb)[0]


# -- case generators -------------------------------------------------------------------------------------------

def _rq(rng):
    return _quat(Rotation.random(random_state=rng))


def _shifted(tab, c, target, L):
    """Move body j along the oracle normal so that the signed distance becomes ``target`` (exact, with that
    normal, for target ≥ 0 from a separated start; an overlap of −target along it otherwise)."""
    d0, n0, _, _ = _oracle(tab, c)
    assert d0 > 0
    xb = np.asarray(c.xb) + (target - d0) * n0
    if target < 0:  # the oracle's (the nearest feature of D at touching may be an edge or vertex of D)
        return c._replace(xb=xb, exact_dist=None, exact_n=None)
    # below ~100 ulps of the coordinates the normal is that of an exact contact: unique only at a face of D
    return c._replace(xb=xb, exact_dist=target, exact_n=n0 if target > FP_TOUCH * L else None)


def _generic(tab, rng, cls, kinds, target, sizes=(1.0, 1.0), offset=0.0):
    ki, kj = rng.choice(kinds, 2)
    s = 10 ** rng.uniform(np.log10(sizes[0]), np.log10(sizes[1]))  # log-uniform scale
    sa, sb = s, s * rng.uniform(0.6, 1.6)
    L = min(sa, sb)
    xa = rng.normal(size=3) * offset * L
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    c = Case(cls, int(ki), int(kj), xa, _rq(rng), sa, xa + u * 12.0 * L, _rq(rng), sb, None, None)
    return _shifted(tab, c, target * L, L)


def _feature(tab, rng, cls, kind, delta):
    """Exact constructions: face–face, edge–edge, vertex–face at signed plane separation ``delta`` (×L)."""
    ki, kj = int(rng.choice([SMALL, FEW, MEDIUM])), int(rng.choice([SMALL, FEW, MEDIUM]))
    va, ta = _local(tab, ki)
    vb, tb = _local(tab, kj)
    sa, sb = 1.0, rng.uniform(0.7, 1.4)
    L = min(sa, sb)
    ra = Rotation.random(random_state=rng)
    xa = rng.normal(size=3)
    na, nb = _face_normals(va, ta), _face_normals(vb, tb)
    spin = rng.uniform(0, 2 * np.pi)
    if kind == "face":
        f = rng.integers(len(ta))
        u = ra.apply(na[f])
        pa = xa + sa * ra.apply(va[ta[f]].mean(axis=0))
        g = rng.integers(len(tb))
        rb = _align(nb[g], -u, spin)
        xb = pa + delta * L * u - sb * rb.apply(vb[tb[g]].mean(axis=0))
    elif kind == "vertex":
        f = rng.integers(len(ta))
        u = ra.apply(na[f])
        pa = xa + sa * ra.apply(va[ta[f]].mean(axis=0))
        w = rng.integers(len(vb))
        cone = nb[np.any(tb == w, axis=1)].sum(axis=0)
        rb = _align(cone, -u, spin)
        xb = pa + delta * L * u - sb * rb.apply(vb[w])
    else:  # edge: the bisector of an edge's two faces is interior to its normal cone
        def edge(v, t, nrm):
            while True:
                f = rng.integers(len(t))
                k = rng.integers(3)
                p, q = t[f, k], t[f, (k + 1) % 3]
                g = [h for h in range(len(t)) if h != f and p in t[h] and q in t[h]][0]
                bis = nrm[f] + nrm[g]
                if np.linalg.norm(bis) > 0.2 and nrm[f] @ nrm[g] < 0.99:
                    return p, q, bis / np.linalg.norm(bis)
        p, q, bisa = edge(va, ta, na)
        u = ra.apply(bisa)
        pa = xa + sa * ra.apply(0.5 * (va[p] + va[q]))
        r_, s_, bisb = edge(vb, tb, nb)
        rb = _align(bisb, -u, spin)
        xb = pa + delta * L * u - sb * rb.apply(0.5 * (vb[r_] + vb[s_]))
    exact = delta * L if delta >= 0 else None
    return Case(cls, ki, kj, xa, _quat(ra), sa, xb, _quat(rb), sb, exact, u if delta > -1e-8 else None)


def _cases(tab, cls, seed):
    rng = np.random.default_rng(seed)
    generic = [SMALL, MEDIUM, ELONG, ELONG2, CUBE, FEW]
    out = []
    if cls == "separated":
        out = [_generic(tab, rng, cls, generic, 10 ** rng.uniform(-4, 0.3)) for _ in range(80)]
    elif cls == "touching":
        out = [_generic(tab, rng, cls, generic, rng.uniform(-1e-9, 1e-9)) for _ in range(30)]
        out += [_feature(tab, rng, cls, ("face", "edge", "vertex")[k % 3], rng.uniform(-1e-9, 1e-9))
                for k in range(30)]
        out += [_generic(tab, rng, cls, generic, 0.0) for _ in range(10)]
    elif cls == "overlapping":
        out = [_generic(tab, rng, cls, generic, -(10 ** rng.uniform(-4, -1))) for _ in range(80)]
    elif cls == "deep":
        for k in range(40):
            ki, kj = (int(x) for x in rng.choice(generic, 2))
            sa, sb = 1.0, rng.uniform(0.6, 1.6)
            xa = rng.normal(size=3)
            xb = xa + rng.normal(size=3) * 0.2
            out.append(Case(cls, ki, kj, xa, _rq(rng), sa, xb, _rq(rng), sb, None, None))
    elif cls == "coincident":  # identical shapes in the same pose: D symmetric about the origin
        for k in generic:
            q = _rq(np.random.default_rng(seed + k))
            out.append(Case(cls, k, k, np.zeros(3), q, 1.0, np.zeros(3), q, 1.0, None, None))
    elif cls in ("face", "edge", "vertex"):
        out = [_feature(tab, rng, cls, cls, d) for d in
               np.concatenate([10 ** rng.uniform(-6, 0, 30), -(10 ** rng.uniform(-5, -1.5, 30))])]
    elif cls == "elongated":
        out = [_generic(tab, rng, cls, [ELONG, ELONG2], t) for t in
               np.concatenate([10 ** rng.uniform(-4, 0, 25), rng.uniform(-1e-9, 1e-9, 10),
                               -(10 ** rng.uniform(-4, -0.7, 25))])]
    elif cls == "sizes":
        out = [_generic(tab, rng, cls, generic, t, sizes=(1e-3, 1e3), offset=10.0) for t in
               np.concatenate([10 ** rng.uniform(-4, 0, 30), -(10 ** rng.uniform(-4, -1, 30))])]
    return out


CLASSES = ["separated", "touching", "overlapping", "deep", "coincident", "face", "edge", "vertex",
           "elongated", "sizes"]
TIES_ALLOWED = {"touching", "deep", "coincident"}


# -- the checks ------------------------------------------------------------------------------------------------

def _angle(a, b):
    return float(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0)))


def _check(tab, c, r, ref, where=""):
    """Assert one result against the oracle; returns 1 when the penetration normal was a tie."""
    status, dist, n, pa, pb = r[0], r[1], np.array(r[2:5]), np.array(r[5:8]), np.array(r[8:11])
    L = min(c.sa, c.sb)
    dref, nref = ref[0], ref[1]
    msg = (f"{where}{c.cls} {c.ki}-{c.kj} s={c.sa:.3g}: status {status} dist {dist / L:.17g}·L, "
           f"oracle {dref / L:.17g}·L")
    assert status >= 0, msg
    assert abs(np.linalg.norm(n) - 1.0) < 1e-12, msg
    assert abs(dist - dref) <= DIST_TOL * L, msg
    if c.exact_dist is not None:
        assert abs(dist - c.exact_dist) <= DIST_TOL * L, msg + f" exact {c.exact_dist / L:.6g}·L"
    tol = TOL * L
    if abs(dist) <= 0.5 * tol:
        assert status == 2, msg
    elif dist > 2 * tol:
        assert status == 0, msg
    elif dist < -2 * tol:
        assert status == 1, msg
    # witnesses: pb − pa = dist·n; each on its core's supporting plane along n and inside its hull
    assert np.linalg.norm(pb - pa - dist * n) <= WIT_TOL * L, msg
    Aw = _world(tab, c.ki, c.xa, c.qa, c.sa)
    Bw = _world(tab, c.kj, c.xb, c.qb, c.sb)
    assert abs((Aw @ n).max() - pa @ n) <= BND_TOL * L, msg
    assert abs((Bw @ n).min() - pb @ n) <= BND_TOL * L, msg
    for W, t, p in ((Aw, _local(tab, c.ki)[1], pa), (Bw, _local(tab, c.kj)[1], pb)):
        fn = _face_normals(W, t)
        assert np.all(np.einsum("ij,ij->i", fn, p - W[t[:, 0]]) <= BND_TOL * L), msg + " witness outside"
    # normal
    if c.exact_n is not None:
        assert _angle(n, c.exact_n) <= ANG_TOL, msg + f" angle to exact {_angle(n, c.exact_n):.3g}"
    if dref > FP_TOUCH * L:
        assert _angle(n, nref) <= ANG_TOL, msg + f" angle {_angle(n, nref):.3g}"
        return 0
    if _angle(n, nref) <= ANG_TOL:
        return 0
    # the normals differ: brute force decides. Our n must attain the depth, and either it is the unique
    # minimiser (coal's normal is then off: coal's EPA normal is not always consistent with its own depth at
    # depths ~1e-10) or the minimisers spread over more than 2·ANG_TOL (a tie: the normal is not unique).
    assert abs(_overlap_along(Aw, Bw, n) + dist) <= DIST_TOL * L, msg + " n does not attain the depth"
    depth, axes, ov = _mtv_axes(Aw, Bw, _local(tab, c.ki)[1], _local(tab, c.kj)[1])
    assert abs(depth + dist) <= DIST_TOL * L, msg + f" brute-force depth {depth / L:.17g}·L"
    best = axes[ov <= depth + DIST_TOL * L]
    spread = max(_angle(best[0], b) for b in best)
    if spread <= 2 * ANG_TOL:
        assert min(_angle(n, b) for b in best) <= ANG_TOL, msg + " not the unique minimiser"
        return 0
    return 1


def _perturbed(c, rng, L):
    """The same pair a DEM step later: both bodies moved by ~1e-4·L and turned by ~1e-4 rad."""
    def turn(q):
        r = Rotation.from_rotvec(rng.normal(size=3) * 1e-4) * Rotation.from_quat([q[1], q[2], q[3], q[0]])
        return _quat(r)
    return c._replace(xa=c.xa + rng.normal(size=3) * 1e-4 * L, xb=c.xb + rng.normal(size=3) * 1e-4 * L,
                      qa=turn(c.qa), qb=turn(c.qb), exact_dist=None, exact_n=None)


@pytest.mark.parametrize("cls", CLASSES)
def test_against_oracle_cold_and_warm(table, cls):
    cases = _cases(table, cls, seed=CLASSES.index(cls) + 7)
    rng = np.random.default_rng(99)
    ties = 0
    it_cold = it_warm = 0
    for c in cases:
        ref = _oracle(table, c)
        r = _query(table, c)
        ties += _check(table, c, r, ref)
        if c.cls in ("face", "edge", "vertex") and max(len(_local(table, c.ki)[0]), len(_local(table, c.kj)[0])) <= 20 \
                and ref[0] < 0:
            Aw = _world(table, c.ki, c.xa, c.qa, c.sa)
            Bw = _world(table, c.kj, c.xb, c.qb, c.sb)
            sat = _sat_depth(Aw, Bw, _local(table, c.ki)[1], _local(table, c.kj)[1])
            assert abs(sat + r[1]) <= DIST_TOL * min(c.sa, c.sb)
        # warm start: the next step's query from this step's normal and hints equals a cold one there
        c2 = _perturbed(c, rng, min(c.sa, c.sb))
        cold = _query(table, c2)
        warm = _query(table, c2, g=r[2:5], ha=r[11], hb=r[12])
        ref2 = _oracle(table, c2)
        ties += _check(table, c2, cold, ref2, "cold ")
        ties += _check(table, c2, warm, ref2, "warm ")
        assert abs(warm[1] - cold[1]) <= DIST_TOL * min(c.sa, c.sb)
        it_cold += cold[13]
        it_warm += warm[13]
    if cls not in TIES_ALLOWED:
        assert ties == 0
    assert it_warm < it_cold, (it_warm, it_cold)  # supports + EPA steps: the warm start saves work


def test_case_count(table):
    n = sum(len(_cases(table, cls, seed=CLASSES.index(cls) + 7)) for cls in CLASSES)
    assert n >= 500


# -- exact, hand-made configurations: cubes (coplanar faces, exact ties, degenerate GJK simplices) ------------

@pytest.mark.parametrize("delta", [0.3, 1e-6, 1e-12, 0.0, -1e-12, -1e-6, -0.05])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_axis_aligned_cubes_face_to_face(table, delta, scale):
    """Two aligned cubes (half side 0.8·s) side by side along x with a lateral offset: distance (or depth)
    exactly δ·s along +x, the origin on a face of D for δ = 0."""
    q = np.array([1.0, 0, 0, 0])
    c = Case("cube", CUBE, CUBE, np.zeros(3), q, scale, np.array([1.6 + delta, 0.3, -0.2]) * scale, q, scale,
             None, None)
    r = _query(table, c)
    assert abs(r[1] - delta * scale) <= 1e-12 * scale
    assert _angle(np.array(r[2:5]), np.array([1.0, 0, 0])) <= 1e-9
    assert np.linalg.norm(np.array(r[8:11]) - r[5:8] - r[1] * np.array(r[2:5])) <= WIT_TOL * scale
    assert r[0] == (2 if abs(delta) * scale <= TOL * scale else (0 if delta > 0 else 1))


def test_coincident_cubes_depth_is_the_width(table):
    q = np.array([1.0, 0, 0, 0])
    c = Case("cube", CUBE, CUBE, np.zeros(3), q, 1.0, np.zeros(3), q, 1.0, None, None)
    r = _query(table, c)
    assert r[0] == 1 and abs(r[1] + 1.6) <= 1e-12
    assert np.max(np.abs(r[2:5])) == pytest.approx(1.0, abs=1e-12)  # one of the six tied axes


def test_edge_on_edge_and_vertex_on_vertex_cubes(table):
    """Cube B turned 45° about z and put edge-to-face; then corner to corner along the diagonal."""
    rz = _quat(Rotation.from_rotvec([0, 0, np.pi / 4]))
    q0 = np.array([1.0, 0, 0, 0])
    h = 0.8
    for delta in (0.1, 1e-9, 0.0, -1e-9, -0.01):
        c = Case("cube", CUBE, CUBE, np.zeros(3), q0, 1.0, np.array([h + h * np.sqrt(2) + delta, 0, 0]), rz, 1.0,
                 None, None)
        r = _query(table, c)
        assert abs(r[1] - delta) <= 1e-12 and _angle(np.array(r[2:5]), [1.0, 0, 0]) <= 1e-6, (delta, r)
    d = np.ones(3) / np.sqrt(3)
    for delta in (0.1, 1e-9, 0.0):
        c = Case("cube", CUBE, CUBE, np.zeros(3), q0, 1.0, np.full(3, 2 * h) + delta * d, q0, 1.0, None, None)
        r = _query(table, c)
        assert abs(r[1] - delta) <= 1e-12, (delta, r)
        if delta > 0:
            assert _angle(np.array(r[2:5]), d) <= 1e-6


# -- support ---------------------------------------------------------------------------------------------------

def test_support_is_the_argmax(table):
    rng = np.random.default_rng(5)
    for k in range(table.n):
        v0, v1 = int(table.vstart[k]), int(table.vstart[k + 1])
        V = table.verts[v0:v1]
        for _ in range(200):
            d = rng.normal(size=3)
            hint = int(rng.integers(v0 - 3, v1 + 3))  # outside [v0, v1) → v0
            s = support(table.verts, table.nstart, table.nbr, v0, v1, d[0], d[1], d[2], hint)
            assert v0 <= s < v1
            assert table.verts[s] @ d >= (V @ d).max() - 1e-14 * np.abs(V).max() * np.linalg.norm(d)
            assert s == support(table.verts, table.nstart, table.nbr, v0, v1, d[0], d[1], d[2], hint)


def test_support_ties_are_deterministic(table):
    """Along +x the cube's four +x vertices tie: any of them is right, and the choice depends only on
    (direction, hint)."""
    v0, v1 = int(table.vstart[CUBE]), int(table.vstart[CUBE + 1])
    for hint in [-1, *range(v0, v1)]:
        s = [support(table.verts, table.nstart, table.nbr, v0, v1, 1.0, 0.0, 0.0, hint) for _ in range(3)]
        assert len(set(s)) == 1 and table.verts[s[0], 0] == pytest.approx(0.8)


# -- status ----------------------------------------------------------------------------------------------------

def test_iteration_caps_give_negative_status(table):
    rng = np.random.default_rng(3)
    sep = _generic(table, rng, "separated", [ELONG], 0.05)
    over = _generic(table, rng, "overlapping", [ELONG], -0.05)
    for c, gjk_cap, epa_cap in ((sep, 1, EPA_MAX_ITER), (over, GJK_MAX_ITER, 1), (over, 1, EPA_MAX_ITER)):
        pos = np.array([c.xa, c.xb])
        quat = np.array([c.qa, c.qb])
        full = core_query(table.verts, table.vstart, table.nstart, table.nbr, pos, quat, 0, c.sa, c.ki, 1, c.sb,
                          c.kj, 0.0, 0.0, 0.0, -1, -1, TOL)
        assert full[0] >= 0 and full[13] > 2
        r = core_query_capped(table.verts, table.vstart, table.nstart, table.nbr, pos, quat, 0, c.sa, c.ki, 1,
                              c.sb, c.kj, 0.0, 0.0, 0.0, -1, -1, TOL, gjk_cap, epa_cap)
        assert r[0] < 0
        assert np.all(np.isfinite(r[1:11]))
        assert abs(np.linalg.norm(r[2:5]) - 1.0) < 1e-9  # a usable (if rough) estimate


def test_near_touching_edge_and_face_pairs_converge_without_the_cap(table):
    """Separated edge–edge and face–face pairs at 1e-12…1e-3 L, cold. Where the closest point of D lies on
    an edge or a diagonal inside one of its facets, GJK used to drop the new support (its barycentric
    weight rounded below zero), fail to see it as repeated (it compared with the reduced simplex only) and
    count the unchanged |v| as progress: the same support came back until the 128-support cap, status −1
    with a correct answer (18 of 1 000 edge–edge pairs of this kind; grainlab 0.5). Each must now agree
    with the oracle and converge in at most 32 supports (the most seen in 2 000 such pairs is 14)."""
    rng = np.random.default_rng(20)
    for k in range(600):
        kind = "edge" if k % 3 else "face"
        c = _feature(table, rng, kind, kind, 10 ** rng.uniform(-12, -3))
        r = _query(table, c)
        _check(table, c, r, _oracle(table, c))
        assert r[13] <= 32, f"{kind} pair {k}: {r[13]} supports"


# -- robustness of the inputs; memory ---------------------------------------------------------------------------

def test_bad_hints_and_guesses_are_ignored(table):
    """Hints from another template (or −1) and a non-finite or zero guess give the cold answer; a non-finite
    position gives a negative status."""
    rng = np.random.default_rng(8)
    for target in (0.05, -0.02):
        c = _generic(table, rng, "separated", [MEDIUM, ELONG], target)
        ref = _query(table, c)
        v0 = int(table.vstart[CUBE])
        for g, ha, hb in (((0.0, 0.0, 0.0), v0, v0), ((np.nan, 0.0, 1.0), -1, -1), ((np.inf, 0.0, 0.0), 10 ** 6, -7),
                          ((0.0, 0.0, 1e-300), -1, -1)):
            r = _query(table, c, g=g, ha=ha, hb=hb)
            assert r[0] >= 0 and abs(r[1] - ref[1]) <= DIST_TOL * min(c.sa, c.sb)
            assert _angle(np.array(r[2:5]), np.array(ref[2:5])) <= ANG_TOL
    # non-finite positions: a failure status, never a number that looks right
    c = _generic(table, rng, "separated", [MEDIUM], 0.05)
    for bad in (np.nan, np.inf):
        r = _query(table, c._replace(xb=c.xb + np.array([bad, 0.0, 0.0])))
        assert r[0] < 0


@njit(cache=True)
def _loop(verts, vstart, nstart, nbr, pos, quat, size, shape, warm):
    """core_query on configurations c = (bodies 2c, 2c + 1), cold then (warm) from its own answer."""
    s = 0.0
    for c in range(pos.shape[0] // 2):
        i, j = 2 * c, 2 * c + 1
        r = core_query(verts, vstart, nstart, nbr, pos, quat, i, size[i], shape[i], j, size[j], shape[j],
                       0.0, 0.0, 0.0, -1, -1, TOL * min(size[i], size[j]))
        s += r[1]
        if warm:
            r = core_query(verts, vstart, nstart, nbr, pos, quat, i, size[i], shape[i], j, size[j], shape[j],
                           r[2], r[3], r[4], r[11], r[12], TOL * min(size[i], size[j]))
            s += r[1]
    return s


def test_separated_queries_allocate_nothing(table):
    """The separated path (cold and warm) makes no heap allocation; a penetrating query makes EPA's two.
    Counted by Numba's allocation statistics around a compiled loop (its arguments cost a fixed few)."""
    nrt = pytest.importorskip("numba.core.runtime._nrt_python")
    from numba.core.runtime import rtsys

    rng = np.random.default_rng(4)

    def arrays(cases):
        pos = np.array([x for c in cases for x in (c.xa, c.xb)], float)
        quat = np.array([x for c in cases for x in (c.qa, c.qb)], float)
        size = np.array([x for c in cases for x in (c.sa, c.sb)], float)
        shape = np.array([x for c in cases for x in (c.ki, c.kj)], np.int64)
        return pos, quat, size, shape

    sep = [_generic(table, rng, "separated", [SMALL, MEDIUM, ELONG, CUBE], 10 ** rng.uniform(-3, 0))
           for _ in range(20)]
    over = [_generic(table, rng, "overlapping", [MEDIUM, ELONG], -0.01) for _ in range(5)]
    counts = {}
    for name, cases in (("sep1", sep[:1]), ("sep", sep), ("over1", over[:1]), ("over", over)):
        args = arrays(cases)
        _loop(table.verts, table.vstart, table.nstart, table.nbr, *args, False)  # compiled before counting
        nrt.memsys_enable_stats()
        try:
            a0 = rtsys.get_allocation_stats().alloc
            _loop(table.verts, table.vstart, table.nstart, table.nbr, *args, name.startswith("sep"))
            counts[name] = rtsys.get_allocation_stats().alloc - a0
        finally:
            nrt.memsys_disable_stats()
    assert counts["sep"] == counts["sep1"], counts  # 40 more separated queries: not one allocation more
    assert counts["over"] - counts["over1"] == 2 * (len(over) - 1), counts  # EPA: two buffers per query


# -- the warm certified facet path ------------------------------------------------------------------------------

@njit(cache=False)  # (not cached: it reaches into the module's internals, which Numba's cache would not follow)
def _warm_facet_code(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol):
    """What the certified facet path does with this warm start (set up as core_query does): −1 not tried
    (no overlap along g, or no contact face), 0 nothing usable, 1 certified, 2 not certified (EPA follows)."""
    pair = _pair(vstart, pos, quat, i, si, ki, j, sj, kj, tol)
    gl = np.sqrt(gx * gx + gy * gy + gz * gz)
    gx, gy, gz = gx / gl, gy / gl, gz / gl
    ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, pair, -gx, -gy, -gz, ha, hb)
    ok, face = _contact_face(verts, nstart, nbr, pair, gx, gy, gz, ia, ib, BAND * (si + sj))
    ov = -(wx * gx + wy * gy + wz * gz)
    if not ok or ov <= 0.0:
        return -1
    return _certified_facet(verts, nstart, nbr, pair, gx, gy, gz, ov, face, np.int64(0), np.int64(GJK_MAX_ITER)).code


def _code(tab, c, g, ha, hb):
    pos = np.array([c.xa, c.xb], float)
    quat = np.array([c.qa, c.qb], float)
    return _warm_facet_code(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, 0, c.sa, c.ki, 1, c.sb, c.kj,
                            g[0], g[1], g[2], ha, hb, TOL * min(c.sa, c.sb))


@pytest.mark.parametrize("cls", ["face", "edge", "vertex"])
def test_certified_facet_path_on_persisting_contacts(table, cls):
    """Exact face–face, edge–edge (the crossing point of the edges is the centre of D's parallelogram facet,
    on the diagonal of both its triangulations) and vertex–face penetrations: warm from the answer of the same
    configuration, and of the configuration a step earlier, the certified path answers (almost always), and
    its answers pass the oracle's checks; elsewhere EPA answered, also checked."""
    cases = [c for c in _cases(table, cls, seed=CLASSES.index(cls) + 7) if c.exact_dist is None]  # δ < 0
    rng = np.random.default_rng(17)
    same = later = 0
    for c in cases:
        r = _query(table, c)
        assert r[1] < 0
        same += _code(table, c, r[2:5], r[11], r[12]) == 1
        warm = _query(table, c, g=r[2:5], ha=r[11], hb=r[12])
        _check(table, c, warm, _oracle(table, c), "warm same ")
        assert abs(warm[1] - r[1]) <= 1e-12 * min(c.sa, c.sb)
        c2 = _perturbed(c, rng, min(c.sa, c.sb))
        later += _code(table, c2, r[2:5], r[11], r[12]) == 1
        warm2 = _query(table, c2, g=r[2:5], ha=r[11], hb=r[12])
        _check(table, c2, warm2, _oracle(table, c2), "warm later ")
    assert same >= 0.9 * len(cases), (same, len(cases))
    assert later >= 0.8 * len(cases), (later, len(cases))


def test_certificate_rejects_a_local_minimum(table):
    """Two aligned elongated cores (aspect 4) side by side, overlapping by 0.01 across their long sides. The
    depth along the long axis is another facet of D, a local minimum of the overlap over directions (~7·L),
    not the global one (≤ 0.01·L): warm from that normal, the certificate must fail and the query still
    return the global depth; warm from the true normal it is certified."""
    v, _ = _local(table, ELONG)
    q = np.array([1.0, 0, 0, 0])
    ext = v.max(axis=0) - v.min(axis=0)
    c = Case("local", ELONG, ELONG, np.zeros(3), q, 1.0, np.array([0.6, ext[1] - 0.01, 0.02]), q, 1.0, None, None)
    cold = _query(table, c)
    ref = _oracle(table, c)
    _check(table, c, cold, ref)
    assert -0.0101 < cold[1] < 0
    for g in (np.array([1.0, 0, 0]), np.array([1.0, 0.05, -0.03]) / np.linalg.norm([1.0, 0.05, -0.03])):
        assert _overlap_along(_world(table, ELONG, c.xa, c.qa, 1.0), _world(table, ELONG, c.xb, c.qb, 1.0), g) > 5.0
        assert _code(table, c, g, -1, -1) != 1
        warm = _query(table, c, g=g)
        _check(table, c, warm, ref, "warm from a local minimum ")
        assert abs(warm[1] - cold[1]) <= DIST_TOL
    assert _code(table, c, cold[2:5], cold[11], cold[12]) == 1
    warm = _query(table, c, g=cold[2:5], ha=cold[11], hb=cold[12])
    _check(table, c, warm, ref, "warm certified ")


@pytest.mark.parametrize("cls", ["overlapping", "deep", "face", "vertex"])
def test_warm_from_arbitrary_normals_and_hints(table, cls):
    """A warm start is only a starting point: random unit normals and random hints inside the templates give
    the cold answer (the certificate rejects whatever does not hold, whichever path answers)."""
    cases = _cases(table, cls, seed=CLASSES.index(cls) + 7)[:20]
    rng = np.random.default_rng(23)
    for c in cases:
        ref = _oracle(table, c)
        cold = _query(table, c)
        for _ in range(3):
            g = rng.normal(size=3)
            g /= np.linalg.norm(g)
            ha = int(rng.integers(table.vstart[c.ki], table.vstart[c.ki + 1]))
            hb = int(rng.integers(table.vstart[c.kj], table.vstart[c.kj + 1]))
            warm = _query(table, c, g=g, ha=ha, hb=hb)
            _check(table, c, warm, ref, "warm random ")
            assert abs(warm[1] - cold[1]) <= DIST_TOL * min(c.sa, c.sb)


def test_certified_warm_penetration_allocates_nothing_and_repeats(table):
    """The certified facet path allocates nothing (EPA's two buffers are the only allocations of a
    penetrating query), and its answers are a pure function of the inputs (bit for bit)."""
    nrt = pytest.importorskip("numba.core.runtime._nrt_python")
    from numba.core.runtime import rtsys

    cases = [c for k in ("face", "edge", "vertex") for c in _cases(table, k, seed=CLASSES.index(k) + 7)
             if c.exact_dist is None]
    cases = [c for c in cases if (lambda r: _code(table, c, r[2:5], r[11], r[12]))(_query(table, c)) == 1][:20]
    assert len(cases) >= 15
    pos = np.array([x for c in cases for x in (c.xa, c.xb)], float)
    quat = np.array([x for c in cases for x in (c.qa, c.qb)], float)
    size = np.array([x for c in cases for x in (c.sa, c.sb)], float)
    shape = np.array([x for c in cases for x in (c.ki, c.kj)], np.int64)
    args = (table.verts, table.vstart, table.nstart, table.nbr, pos, quat, size, shape)
    _loop(*args, True)
    counts = {}
    for warm in (False, True):
        nrt.memsys_enable_stats()
        try:
            a0 = rtsys.get_allocation_stats().alloc
            s = _loop(*args, warm)
            counts[warm] = rtsys.get_allocation_stats().alloc - a0
        finally:
            nrt.memsys_disable_stats()
        assert s == _loop(*args, warm)  # the same sums, bit for bit
    assert counts[True] == counts[False], counts  # cold (EPA) as many as cold + warm: the warm ones none


# -- the cached facet (Result.facet, core_query_cached) ------------------------------------------------------

def _query_cached(tab, c, r):
    """core_query_cached on c, warm from the answer r (its normal, hints and facet)."""
    pos = np.array([c.xa, c.xb], float)
    quat = np.array([c.qa, c.qb], float)
    facet = tuple(np.int64(x) for x in r[14])
    return core_query_cached(tab.verts, tab.vstart, tab.nstart, tab.nbr, pos, quat, 0, c.sa, c.ki, 1, c.sb, c.kj,
                             r[2], r[3], r[4], r[11], r[12], facet, TOL * min(c.sa, c.sb))


@pytest.mark.parametrize("cls, share", [("face", 0.0), ("edge", 0.8), ("vertex", 0.8)])
def test_cached_facet_is_certified_again_a_step_later(table, cls, share):
    """Persisting face–face, edge–edge and vertex–face penetrations: a certified answer carries its facet
    (T's and the apex's vertex pairs, all in the pair's templates); a DEM step later that facet alone
    answers (iters = 1: no GJK, no EPA) for at least ``share`` of the pairs (measured: 26 and 24 of 29), and
    every answer, from the facet or not, passes the oracle's checks. An exact face–face contact is
    degenerate: the step's turn of 1e-4 rad splits D's facet there into thin vertex–face and edge–edge
    facets, so the cached triangle is rarely D's facet any more (2 of 30); the warm path then answers."""
    cases = [c for c in _cases(table, cls, seed=CLASSES.index(cls) + 7) if c.exact_dist is None]
    rng = np.random.default_rng(23)
    with_facet = fast = 0
    for c in cases:
        r = _query(table, c)
        warm = _query(table, c, g=r[2:5], ha=r[11], hb=r[12])
        if warm[14][0] < 0:
            continue
        with_facet += 1
        fa, fb = warm[14][:4], warm[14][4:]
        assert all(table.vstart[c.ki] <= v < table.vstart[c.ki + 1] for v in fa)
        assert all(table.vstart[c.kj] <= v < table.vstart[c.kj + 1] for v in fb)
        c2 = _perturbed(c, rng, min(c.sa, c.sb))
        r2 = _query_cached(table, c2, warm)
        _check(table, c2, r2, _oracle(table, c2), "cached facet ")
        ref = _query(table, c2, g=warm[2:5], ha=warm[11], hb=warm[12])  # the same step without the facet
        assert abs(r2[1] - ref[1]) <= 1e-12 * min(c.sa, c.sb)
        fast += r2[13] == 1
    assert with_facet >= 0.8 * len(cases), (with_facet, len(cases))
    assert fast >= share * with_facet, (fast, with_facet)


def test_foreign_and_broken_facets_never_give_a_wrong_answer(table):
    """The facet is only a seed: the facet of another pair, random vertex pairs of the right templates,
    and indices outside them give the answer core_query gives without a facet (checked against the oracle
    too), never a wrong one."""
    rng = np.random.default_rng(31)
    cases = [c for k in ("overlapping", "face", "vertex", "edge") for c in _cases(table, k, seed=CLASSES.index(k) + 7)
             if c.exact_dist is None][::3]
    donors = []
    for c in cases:
        r = _query(table, c)
        w = _query(table, c, g=r[2:5], ha=r[11], hb=r[12])
        if w[14][0] >= 0:
            donors.append(w)
    assert len(donors) >= 5
    for k, c in enumerate(cases):
        r = _query(table, c)
        va = np.arange(table.vstart[c.ki], table.vstart[c.ki + 1])
        vb = np.arange(table.vstart[c.kj], table.vstart[c.kj + 1])
        donor = donors[k % len(donors)][14]
        random = tuple(rng.choice(va, 4)) + tuple(rng.choice(vb, 4))
        outside = (-5, 0, 1, 2, 3, 4, 5, 10 ** 6)
        for facet in (donor, random, outside):
            f = r._replace(facet=tuple(int(x) for x in facet))
            got = _query_cached(table, c, f)
            _check(table, c, got, _oracle(table, c), f"facet {facet} ")
            assert abs(got[1] - r[1]) <= 1e-12 * min(c.sa, c.sb)


def test_only_certified_answers_carry_a_facet(table):
    """Separated pairs and EPA's answers (cold queries) carry no facet: the fast path is only ever seeded by
    a certificate."""
    rng = np.random.default_rng(5)
    for cls, kinds in (("separated", [SMALL, MEDIUM, ELONG]), ("overlapping", [MEDIUM, ELONG])):
        for _ in range(10):
            c = _generic(table, rng, cls, kinds, 10 ** rng.uniform(-3, -1) * (1 if cls == "separated" else -1))
            r = _query(table, c)
            assert r[14] == (-1,) * 8
