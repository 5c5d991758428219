"""Rounded convex polyhedra: exact mass properties, descriptors, unit-scale templates and the shape file.

Independent references: closed forms (box, regular tetrahedron, rounded box assembled from boxes,
cylinders and a ball), trimesh's mass properties (core, and fine tessellations of the rounded body that
are provably bracketed), and a refined spherical quadrature of the vertex cones.
"""

import itertools
import json
import math
import os
import re

import numpy as np
import pytest
import trimesh

from grainlab.shapes import polyhedron as P
from grainlab.shapes import shapefile as F
from grainlab.shapes.table import ShapeTable, hull

# Exact formulas evaluated in double precision on O(1) data: sums of O(100) terms of size O(1) lose at most
# a few hundred ulps, so 1e-12 relative is a tight but safe bound for every "exact" comparison below.
EXACT = 1e-12


def box_points(a, b, c):
    return np.array(list(itertools.product([-a / 2, a / 2], [-b / 2, b / 2], [-c / 2, c / 2])))


def ellipsoid_points(n, axes, seed):
    """n points on an ellipsoid: all of them are hull vertices, in input order."""
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True) * np.asarray(axes)


def random_rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max()


def canonical_tris(tris):
    """Triangles as a set, each rotated to start at its smallest index (orientation kept)."""
    t = np.asarray(tris)
    k = np.argmin(t, axis=1)
    return {tuple(np.roll(row, -i)) for row, i in zip(t.tolist(), k)}


def sphere_net(subdivisions):
    """Unit icosphere vertices and the inradius ρ of their hull: B(ρ) ⊂ hull ⊂ B(1)."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    tri = s.vertices[s.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return s.vertices, float(np.einsum("ij,ij->i", n, tri[:, 0]).min())


def tessellated(verts, r, sub=3):
    """Hull of the core vertices offset by r × (icosphere points) = core ⊕ r·hull(net), as a trimesh. Since
    B(ρ) ⊂ hull(net) ⊂ B(1): core ⊕ B(ρ r) ⊂ tessellation ⊂ core ⊕ B(r) (converges from inside)."""
    net, rho = sphere_net(sub)
    return trimesh.Trimesh((verts[:, None, :] + r * net[None]).reshape(-1, 3)).convex_hull, rho


# --------------------------------------------------------------------------------------- core, r = 0

def test_box_core_closed_forms():
    a, b, c = 1.0, 2.0, 3.0
    v, t = hull(box_points(a, b, c) + [0.3, -0.2, 5.0])
    mp = P.mass_properties(v, t, 0.0)
    V = a * b * c
    assert mp["volume"] == pytest.approx(V, rel=EXACT)
    assert mp["surface"] == pytest.approx(2 * (a * b + b * c + c * a), rel=EXACT)
    assert np.allclose(mp["centroid"], [0.3, -0.2, 5.0], rtol=0, atol=EXACT * 5)
    expect = V / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert rel(mp["inertia"], expect) < EXACT


def test_regular_tetrahedron_closed_forms():
    s = 2.0  # edge length 2√2
    v, t = hull(np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * s / 2)
    edge = s * math.sqrt(2)
    mp = P.mass_properties(v, t, 0.0)
    V = edge ** 3 / (6 * math.sqrt(2))
    assert mp["volume"] == pytest.approx(V, rel=EXACT)
    assert rel(mp["inertia"], V * edge ** 2 / 20 * np.eye(3)) < EXACT  # I = m a² / 20, isotropic
    # rounded: Steiner with M = ½ · 6 a (π − arccos(1/3)) (dihedral angle arccos 1/3) checks the edge angles
    r = 0.37
    S0 = math.sqrt(3) * edge ** 2
    M = 0.5 * 6 * edge * (math.pi - math.acos(1 / 3))
    mp = P.mass_properties(v, t, r)
    assert mp["volume"] == pytest.approx(V + S0 * r + M * r * r + 4 / 3 * math.pi * r ** 3, rel=EXACT)
    assert mp["surface"] == pytest.approx(S0 + 2 * M * r + 4 * math.pi * r * r, rel=EXACT)


def test_core_matches_trimesh_on_random_hull():
    pts = np.random.default_rng(1).normal(size=(40, 3)) * [2.0, 1.0, 0.5] + [1.0, 2.0, 3.0]
    v, t = hull(pts)
    mp = P.mass_properties(v, t, 0.0)
    ref = trimesh.Trimesh(pts).convex_hull  # trimesh's own hull and integrals
    # both exact formulas, so only rounding differs: EXACT
    assert mp["volume"] == pytest.approx(ref.volume, rel=EXACT)
    assert mp["surface"] == pytest.approx(ref.area, rel=EXACT)
    assert np.allclose(mp["centroid"], ref.center_mass, rtol=0, atol=EXACT * 4)
    assert rel(mp["inertia"], ref.moment_inertia) < EXACT


# --------------------------------------------------------------------------------------- rounded body

def rounded_box_inertia(a, b, c, r):
    """Closed form, assembled independently: box ∪ 3 pairs of slabs (boxes) ∪ 12 quarter cylinders (per
    edge direction, 4 quarters = one cylinder offset to the edges) ∪ 8 ball octants (= one ball offset to
    the corners). Returns the principal moments (the rounded box is centred and axis-aligned)."""
    def box(lo, hi):  # (∫x², ∫y², ∫z²) over an axis-aligned box
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        w = hi - lo
        return (hi ** 3 - lo ** 3) / 3 * np.prod(w) / w

    L = np.array([a, b, c])
    h = L / 2
    J = box(-h, h)
    for k in range(3):  # slab pair on the ±k faces
        lo, hi = -h.copy(), h.copy()
        lo[k], hi[k] = h[k], h[k] + r
        J = J + 2 * box(lo, hi)
    for k in range(3):  # 4 quarter cylinders along axis k, length L[k], at (±h_i, ±h_j)
        for q in range(3):
            if q == k:
                J[q] += math.pi * r * r * L[k] ** 3 / 12
            else:  # 4 [(L_q/2)² V_q + L_q ∫_q ρcosφ + ∫_q ρ²cos²φ], V_q = π r² L_k / 4
                J[q] += math.pi * r * r * L[k] * L[q] ** 2 / 4 + 4 / 3 * L[q] * L[k] * r ** 3 \
                    + math.pi * L[k] * r ** 4 / 4
    for q in range(3):  # 8 octants: 8 [(L_q/2)² π r³/6 + L_q π r⁴/16 + π r⁵/30]
        J[q] += math.pi * L[q] ** 2 * r ** 3 / 3 + math.pi * L[q] * r ** 4 / 2 + 4 * math.pi * r ** 5 / 15
    return np.array([J[1] + J[2], J[0] + J[2], J[0] + J[1]])


@pytest.mark.parametrize("abc,r", [((1.0, 2.0, 3.0), 0.3), ((0.2, 0.5, 4.0), 1.5), ((1.0, 1.0, 1.0), 1e-4)])
def test_rounded_box_closed_forms(abc, r):
    a, b, c = abc
    v, t = hull(box_points(a, b, c))
    mp = P.mass_properties(v, t, r)
    V = a * b * c + 2 * (a * b + b * c + c * a) * r + math.pi * r * r * (a + b + c) + 4 / 3 * math.pi * r ** 3
    S = 2 * (a * b + b * c + c * a) + 2 * math.pi * r * (a + b + c) + 4 * math.pi * r * r
    assert mp["volume"] == pytest.approx(V, rel=EXACT)
    assert mp["surface"] == pytest.approx(S, rel=EXACT)
    assert np.abs(mp["centroid"]).max() < EXACT * (a + b + c + r)
    assert rel(mp["inertia"], np.diag(rounded_box_inertia(a, b, c, r))) < EXACT


def test_rounded_box_against_trimesh_tessellation():
    a, b, c, r = 1.0, 2.0, 3.0, 0.4
    v, t = hull(box_points(a, b, c))
    mesh, rho = tessellated(v, r)
    outer, inner = P.mass_properties(v, t, r), P.mass_properties(v, t, rho * r)
    # core ⊕ B(ρr) ⊂ tessellation ⊂ core ⊕ B(r), all centred by symmetry (the icosphere is symmetric under
    # each coordinate reflection): volume and each diagonal moment ∫(y²+z²) etc. are monotone under
    # inclusion, so trimesh's values must lie in [inner, outer] (slack 1e-12 for rounding); the bracket
    # width is the discretisation bound, O(r(1−ρ)) ≈ 0.2 % here.
    slack = 1e-12
    assert inner["volume"] * (1 - slack) <= mesh.volume <= outer["volume"] * (1 + slack)
    lo, hi, got = np.diag(inner["inertia"]), np.diag(outer["inertia"]), np.diag(mesh.moment_inertia)
    assert np.all(lo * (1 - slack) <= got) and np.all(got <= hi * (1 + slack))
    assert np.abs(mesh.moment_inertia - np.diag(got)).max() < 1e-9 * got.max()
    assert rel(hi, rounded_box_inertia(a, b, c, r)) < EXACT


def test_rounded_random_hull_against_trimesh_tessellation():
    v, t = hull(np.random.default_rng(2).normal(size=(25, 3)) * [1.5, 1.0, 0.6])
    r = 0.3
    mesh, rho = tessellated(v, r)
    outer, inner = P.mass_properties(v, t, r), P.mass_properties(v, t, rho * r)
    dV = outer["volume"] - inner["volume"]
    assert inner["volume"] * (1 - 1e-12) <= mesh.volume <= outer["volume"] * (1 + 1e-12)
    # the tessellation differs from the rounded body by a set of volume ≤ dV within R of the centroid;
    # each entry of ∫xxᵀ about a fixed point changes by ≤ dV R², re-centring adds ≤ 3 dV R², and
    # I = tr(C)·1 − C multiplies by ≤ 4: |ΔI| ≤ 16 dV R²
    R = np.linalg.norm(v - outer["centroid"], axis=1).max() + r
    assert np.abs(mesh.moment_inertia - outer["inertia"]).max() <= 16 * dV * R * R
    assert np.abs(mesh.center_mass - outer["centroid"]).max() <= 2 * dV * R / inner["volume"]
    # and it is much closer than that bound in practice: 1 % of the inertia
    assert rel(mesh.moment_inertia, outer["inertia"]) < 1e-2


def _spherical_quadrature(fan, levels):
    """∫dΩ, ∫u dΩ, ∫uuᵀ dΩ over spherical triangles fan [k, 3, 3], each split 4^levels times; exact
    sub-triangle areas (Van Oosterom–Strackee) times the integrand at the normalised vertex mean."""
    def unit(x):
        return x / np.linalg.norm(x, axis=-1, keepdims=True)
    a, b, c = fan[:, 0], fan[:, 1], fan[:, 2]
    for _ in range(levels):
        ab, bc, ca = unit(a + b), unit(b + c), unit(c + a)
        a, b, c = (np.concatenate(x) for x in ([a, ab, ca, ab], [ab, b, bc, bc], [ca, bc, c, ca]))
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    w = 2 * np.arctan2(dot(a, np.cross(b, c)), 1 + dot(a, b) + dot(b, c) + dot(c, a))
    u = unit(a + b + c)
    return w.sum(), w @ u, np.einsum("k,ki,kj->ij", w, u, u)


def test_vertex_cones_closed_form_against_quadrature():
    v, t = hull(np.random.default_rng(5).normal(size=(12, 3)))
    omega, U, T = P.normal_cones(v, t)
    # the cones tile the unit ball
    assert omega.sum() == pytest.approx(4 * math.pi, rel=EXACT)
    assert np.abs(U.sum(0)).max() < EXACT
    assert np.abs(T.sum(0) - 4 * math.pi / 3 * np.eye(3)).max() < EXACT
    assert omega.min() > 0
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for k in range(v.shape[0]):
        normals = n[np.any(t == k, axis=1)]  # the normal cone's corners, ordered around their mean
        m = normals.mean(0) / np.linalg.norm(normals.mean(0))
        e1 = np.cross(m, [0.3, 0.5, 0.7])
        e1 /= np.linalg.norm(e1)
        normals = normals[np.argsort(np.arctan2(normals @ np.cross(m, e1), normals @ e1))]
        fan = np.stack([np.repeat(normals[:1], len(normals) - 2, 0), normals[1:-1], normals[2:]], axis=1)
        q5, q6 = _spherical_quadrature(fan, 5), _spherical_quadrature(fan, 6)
        # the areas are exact; the moments converge at second order (error ×¼ per level, observed: 3e-4 at
        # level 5), so Richardson (4 q6 − q5)/3 removes the h² term; the O(h⁴) remainder is ~3e-8 here
        # (5e-7 already at levels 4/5), so 1e-6 has a wide margin yet is 300× below the raw level-5 error
        assert q6[0] == pytest.approx(omega[k], rel=EXACT)
        for j, ref in ((1, U[k]), (2, T[k])):
            assert np.abs((4 * q6[j] - q5[j]) / 3 - ref).max() < 1e-6


# --------------------------------------------------------------------------------------- descriptors

def test_sphericity_cube_and_icosphere():
    v, t = hull(box_points(2.0, 2.0, 2.0))
    mp = P.mass_properties(v, t, 0.0)
    psi_cube = math.pi ** (1 / 3) * 6 ** (2 / 3) / 6  # ≈ 0.806 (Eq. 10 for V = a³, S = 6a²)
    assert P.sphericity(mp["volume"], mp["surface"]) == pytest.approx(psi_cube, rel=EXACT)
    assert psi_cube == pytest.approx(0.806, abs=5e-4)
    ico = trimesh.creation.icosphere(subdivisions=4, radius=3.0)
    v, t = hull(ico.vertices)
    mp = P.mass_properties(v, t, 0.0)
    psi = P.sphericity(mp["volume"], mp["surface"])
    # the analytic value for the polyhedron's own V and S (trimesh's): (36πV²)^(1/3)/S
    assert psi == pytest.approx((36 * math.pi * ico.volume ** 2) ** (1 / 3) / ico.area, rel=EXACT)
    assert 0.999 < psi < 1.0  # 2562 vertices: 1 − ψ = O(h²) ≈ 2e-4
    # a rounded body tends to a ball as r grows: ψ → 1
    v, t = hull(box_points(1.0, 1.0, 1.0))
    mp = P.mass_properties(v, t, 100.0)
    assert 0.99 < P.sphericity(mp["volume"], mp["surface"]) < 1.0


def test_principal_dimensions_and_aspect_ratio():
    v = box_points(1.0, 3.0, 2.0)
    dims = P.principal_dimensions(v, 0.25)
    assert dims == pytest.approx((3.5, 2.5, 1.5), rel=EXACT)
    assert P.aspect_ratio(dims) == pytest.approx(3.5 / 2.5, rel=EXACT)
    R = random_rotation(3)
    assert P.principal_dimensions(v @ R.T, 0.25, axes=R) == pytest.approx(dims, rel=EXACT)


# --------------------------------------------------------------------------------------- templates

def test_template_normalisation():
    pts = ellipsoid_points(60, [3.0, 1.5, 1.0], seed=7) @ random_rotation(1).T * 0.01 + [5.0, -2.0, 1.0]
    p = P.polyhedron(pts, 0.2, name="ell")
    assert p.verts.shape == (60, 3) and p.tris.shape == (2 * 60 - 4, 3)
    mp = P.mass_properties(p.verts, p.tris, p.rounding)  # the sweep radius at unit scale is `rounding`
    assert mp["volume"] == pytest.approx(4 / 3 * math.pi, rel=EXACT)
    assert p.volume == pytest.approx(4 / 3 * math.pi, rel=EXACT)
    assert np.abs(mp["centroid"]).max() < EXACT
    I = mp["inertia"]
    assert np.abs(I - np.diag(np.diag(I))).max() < EXACT * I.max()
    assert np.allclose(np.diag(I), p.inertia, rtol=EXACT, atol=0)
    assert p.inertia[0] < p.inertia[1] < p.inertia[2]
    # right-handed: the template is a proper rotation (det +1) of the input, scaled (vertex order kept)
    X, Y = pts - pts.mean(0), p.verts - p.verts.mean(0)
    Uu, s, Vt = np.linalg.svd(Y.T @ X)
    Q = Uu @ Vt  # best orthogonal map (reflections allowed) with X ≈ scale · Y Q
    scale = s.sum() / np.sum(Y * Y)
    assert np.linalg.det(Q) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(scale * Y @ Q - X).max() < 1e-10 * np.abs(X).max()
    # the volume-equivalent radius is 1 and the sweep radius is `rounding`: the rounded body reaches the bound
    table = ShapeTable.of([p])
    assert table.volume[0] == p.volume and table.rounding[0] == 0.2
    assert table.bound[0] == pytest.approx(np.linalg.norm(p.verts, axis=1).max() + 0.2, rel=EXACT)
    d = p.descriptors()
    assert d["L1"] >= d["L2"] >= d["L3"] and d["aspect_ratio"] == pytest.approx(d["L1"] / d["L2"])
    core = P.principal_dimensions(p.verts, 0.0)  # widths of the core: the rounded ones minus 2 × rounding
    assert (d["L1"], d["L2"], d["L3"]) == pytest.approx(tuple(x + 0.4 for x in core), rel=EXACT)
    assert core[0] / core[2] == pytest.approx(3.0, rel=0.15)  # 60 points of a 3 : 1.5 : 1 ellipsoid
    assert all(isinstance(x, (int, float)) and not isinstance(x, np.generic) for x in d.values())


def test_with_rounding_keeps_the_core_shape():
    p = P.polyhedron(ellipsoid_points(40, [2.0, 1.2, 1.0], seed=4), 1e-4, name="P")
    q = p.with_rounding(0.5)  # Fig. 9: the same core, more rounded, renormalised
    assert q.rounding == 0.5 and q.name == "P"
    assert q.volume == pytest.approx(4 / 3 * math.pi, rel=EXACT)
    assert q.sphericity > p.sphericity and q.aspect_ratio < p.aspect_ratio
    dp = np.linalg.norm(p.verts[:, None] - p.verts[None], axis=2)
    dq = np.linalg.norm(q.verts[:, None] - q.verts[None], axis=2)
    ratio = dq[dp > 0] / dp[dp > 0]  # the cores are similar: one ratio, < 1 (the core shrinks)
    assert np.ptp(ratio) < 1e-12 and ratio[0] < 1
    assert q.with_rounding(1e-4).descriptors() == pytest.approx(p.descriptors(), rel=1e-12)


def test_descriptors_invariant_under_pose_and_scale():
    pts = np.random.default_rng(9).normal(size=(30, 3)) * [2.0, 1.0, 0.7]
    p = P.polyhedron(pts, 0.05)
    for seed, s, shift in [(1, 1e-3, [1.0, 2.0, 3.0]), (2, 250.0, [-40.0, 0.0, 7.0])]:
        q = P.polyhedron(s * pts @ random_rotation(seed).T + shift, 0.05)
        assert q.descriptors() == pytest.approx(p.descriptors(), rel=1e-10)
        # the template itself does not depend on the pose (deterministic frame signs)
        assert np.abs(q.verts - p.verts).max() < 1e-9
        assert canonical_tris(q.tris) == canonical_tris(p.tris)  # same hull (Qhull's order may differ)


@pytest.mark.parametrize("points,rounding,kw,match", [
    (np.c_[np.random.default_rng(0).normal(size=(10, 2)), np.zeros(10)], 0.1, {}, "coplanar"),
    (np.eye(3), 0.1, {}, "at least 4"),
    (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]]), 0.1, {}, r"points\[3, 2\] = nan: must be finite"),
    (box_points(1, 1, 1), 0.0, {}, r"rounding = 0.0: must be in \(0, 1\)"),
    (box_points(1, 1, 1), 1.0, {}, r"rounding = 1.0: must be in \(0, 1\)"),
    (box_points(1, 1, 1), -1, {}, r"rounding = -1: must be in \(0, 1\)"),
    (box_points(1, 1, 1), float("nan"), {}, r"rounding = nan: must be in \(0, 1\)"),
    (np.vstack([box_points(1, 1, 1), [[0.1, 0, 0], [0, 0.2, 0]]]), 0.1, {"convex_hull": False},
     r"2 of 10 points lie strictly inside the convex hull .*--hull"),
])
def test_bad_input(points, rounding, kw, match):
    with pytest.raises(ValueError, match=match) as info:
        P.polyhedron(points, rounding, **kw)
    assert "\n" not in str(info.value)


def test_convex_hull_option():
    inner = np.vstack([box_points(1, 1, 1), [[0.1, 0, 0]]])
    assert P.polyhedron(inner, 0.1).verts.shape == (8, 3)  # default: the hull
    on_face = np.vstack([box_points(1, 1, 1), [[0.5, 0.1, 0.2]]])  # on the surface: not strictly inside
    assert P.polyhedron(on_face, 0.1, convex_hull=False).verts.shape == (8, 3)


# --------------------------------------------------------------------------------------- shape file

@pytest.fixture
def shape():
    return P.polyhedron(ellipsoid_points(30, [2.3, 1.0, 0.75], seed=3), 1e-4, name="P1",
                        meta={"source": "test", "scale": np.float64(2.5)})


def test_shape_file_round_trip(shape, tmp_path):
    path = tmp_path / "p1.json"
    F.save(shape, path)
    F.save(shape, path)  # overwrite in place
    assert os.listdir(tmp_path) == ["p1.json"]  # no temporary file left behind
    doc = json.loads(path.read_text())
    assert doc["format"] == "grainlab-shape" and doc["version"] == 1 and len(doc["sha256"]) == 64
    back = F.load(path)
    assert back.name == "P1" and back.meta == {"source": "test", "scale": 2.5}
    # re-derived from the stored vertices: equal up to the rounding of the renormalisation
    assert np.abs(back.verts - shape.verts).max() < 1e-13
    assert back.descriptors() == pytest.approx(shape.descriptors(), rel=1e-13)
    assert np.allclose(back.inertia, shape.inertia, rtol=1e-13, atol=0)
    # the checksum is over the values, not the layout
    path.write_text(json.dumps(doc, indent=4))
    assert F.load(path).descriptors() == pytest.approx(shape.descriptors(), rel=1e-13)


def _expect_error(path, match):
    with pytest.raises(F.ShapeFileError, match="^" + re.escape(str(path)) + ": " + match) as info:
        F.load(path)
    assert "\n" not in str(info.value)


def test_shape_file_truncated(shape, tmp_path):
    path = tmp_path / "p1.json"
    F.save(shape, path)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    _expect_error(path, r"truncated or not JSON \(")
    _expect_error(tmp_path / "missing.json", r"cannot read")


def test_shape_file_altered_vertex(shape, tmp_path):
    path = tmp_path / "p1.json"
    F.save(shape, path)
    doc = json.loads(path.read_text())
    doc["vertices"][0][0] += 1e-9
    path.write_text(json.dumps(doc))
    _expect_error(path, "checksum mismatch: the file was altered")


def test_shape_file_wrong_format_and_version(shape, tmp_path):
    path = tmp_path / "p1.json"
    for key, value, match in [("format", "other", "format = 'other'"), ("version", 2, "version = 2")]:
        F.save(shape, path)
        doc = json.loads(path.read_text())
        doc[key] = value
        doc["sha256"] = F.checksum(doc)
        path.write_text(json.dumps(doc))
        _expect_error(path, match)


def test_shape_file_is_rederived_not_trusted(shape, tmp_path):
    """A consistent checksum does not make wrong numbers right: descriptors are recomputed, arrays checked."""
    path = tmp_path / "p1.json"
    cases = [
        (lambda d: d["descriptors"].update(L1=d["descriptors"]["L1"] * (1 + 1e-6)), "descriptors: L1 = "),
        (lambda d: d.pop("meta"), "missing key 'meta'"),
        (lambda d: d["triangles"].__setitem__(0, [0, 1, 99]), r"triangles\[0\] = \[0, 1, 99\]"),
        (lambda d: d["vertices"].__setitem__(1, [0.0, "x", 1.0]), r"vertices\[1\] = "),
        (lambda d: d.update(rounding=1.5), r"rounding = 1.5: must be in \(0, 1\)"),
        (lambda d: d["vertices"].append([0.0, 0.0, 0.0]), "shape 'P1': 1 of 31 points lie strictly inside"),
    ]
    for change, match in cases:
        F.save(shape, path)
        doc = json.loads(path.read_text())
        change(doc)
        doc["sha256"] = F.checksum(doc)
        path.write_text(json.dumps(doc))
        _expect_error(path, match)
