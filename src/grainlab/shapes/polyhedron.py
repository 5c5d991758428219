"""Rounded convex polyhedra: exact mass properties, shape descriptors and unit-scale templates.

A grain of the polyhedron model (Mohamed et al. 2021, Sections 2.1 and 3.2) is a convex *core* polyhedron
swept by a ball of radius ``r`` (the rounding, Eq. 1): the rounded body is the Minkowski sum core ⊕ B(r).

Contract (lengths in any consistent unit, unit density):

``mass_properties(verts [v, 3], tris [t, 3], r ≥ 0)`` -> dict of the ROUNDED body
    ``volume`` (length³), ``centroid`` [3], ``inertia`` [3, 3] (about the centroid, length⁵),
    ``surface`` (length²), plus the Steiner coefficients of the core ``core_volume`` V0,
    ``core_surface`` S0 and ``mean_curvature_integral`` M = ½ Σ_e L_e (π − θ_e), so that
    V(r) = V0 + S0 r + M r² + 4/3 π r³ and S(r) = S0 + 2 M r + 4 π r².
    ``tris`` must be a closed, outward counter-clockwise triangle mesh of the convex hull of ``verts``
    (as returned by :func:`grainlab.shapes.table.hull`).

The rounded body is cut exactly into the core, one right prism per triangle (face × [0, r] along its
outward normal), one cylindrical wedge per hull edge (radius r, opening angle α_e = π − θ_e between the
normals of its two triangles) and one spherical cone per vertex (radius r, solid angle Ω_v = the vertex's
normal cone; Σ_v Ω_v = 4π). Every piece is integrated in closed form, including the vertex cones:
with K the unit cone over the spherical polygon Ω_v, the divergence theorem on K gives

    ∫_Ω u dΩ     = −Σ_e  (α_e / 2) ê_e                    (e: hull edges at v, ê_e pointing away from v)
    ∫_Ω u uᵀ dΩ  = (Ω_v / 3) 1 − Σ_e  (1/3) W_e ê_eᵀ      (W_e = ∫_0^α u dφ = sin α n1 + (1 − cos α) w2)
    Ω_v          = 2π − Σ (corner angles of the triangles at v)     (Gauss–Bonnet)

so no quadrature is used and the results are exact up to floating-point rounding (relative ~1e-15
for well-shaped meshes; tests check them against closed forms, trimesh and a spherical quadrature).

``polyhedron(points [m, 3], rounding, ...)`` -> :class:`Polyhedron`, a template normalised as the
:meth:`grainlab.shapes.table.ShapeTable.of` contract requires: the volume-equivalent radius of the
rounded body is 1 (volume 4/3 π), its centroid is the origin, the body frame is its principal frame
(inertia diagonal, I1 ≤ I2 ≤ I3, right-handed) and the sweep radius at that scale equals ``rounding``
(PFC's relative rounding: sweep radius / volume-equivalent radius, Section 3.2).

Descriptors (Section 2.3): principal dimensions L1 ≥ L2 ≥ L3 = widths of the rounded body along its
principal axes, aspect ratio L1 / L2, true sphericity ψ = S_sphere / S_particle (Eq. 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grainlab.shapes.table import hull

_FOUR_THIRDS_PI = 4.0 * math.pi / 3.0


# ---------------------------------------------------------------------------------------------------
# mesh bookkeeping
# ---------------------------------------------------------------------------------------------------

def _mesh(verts, tris):
    """Checked float/int copies of a closed, consistently oriented triangle mesh."""
    v = np.asarray(verts, dtype=np.float64)
    t = np.asarray(tris)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4:
        raise ValueError(f"verts: shape {v.shape}: must be [v, 3] with v ≥ 4")
    if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] < 4 or not np.issubdtype(t.dtype, np.integer):
        raise ValueError(f"tris: shape {t.shape} ({t.dtype}): must be integer [t, 3] with t ≥ 4")
    bad = ~np.isfinite(v)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"verts[{i}, {j}] = {float(v[i, j])!r}: must be finite")
    t = t.astype(np.int64)
    if t.min() < 0 or t.max() >= v.shape[0]:
        raise ValueError(f"tris: index range [{t.min()}, {t.max()}]: must be in [0, {v.shape[0] - 1}]")
    return v, t


def _half_edges(t, nv):
    """Directed edges src→dst of every triangle, the twin of each, and the triangle each belongs to."""
    src = t.ravel()
    dst = t[:, [1, 2, 0]].ravel()
    face = np.repeat(np.arange(t.shape[0]), 3)
    key = src * nv + dst
    order = np.argsort(key, kind="stable")
    ks = key[order]
    if np.any(ks[1:] == ks[:-1]):
        raise ValueError("tris: a directed edge occurs twice; the mesh must be closed and consistently "
                         "oriented (outward counter-clockwise)")
    pos = np.searchsorted(ks, dst * nv + src)
    pos = np.minimum(pos, ks.size - 1)
    twin = order[pos]
    if np.any(key[twin] != dst * nv + src):
        raise ValueError("tris: an edge has no opposite edge; the mesh must be closed and consistently "
                         "oriented (outward counter-clockwise)")
    return src, dst, face, twin


def _unit_normals(v, t, src, twin, face):
    """Unit outward normals [t, 3] and areas [t] of the triangles. A sliver (near-zero area relative to
    its longest edge, e.g. from Qhull's triangulation of a merged facet) gets the mean of its neighbours'
    normals: it lies in a facet or along an edge, so any normal of that facet or edge keeps the
    decomposition exact (its prism has no volume, its wedges split the edge's wedge)."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    cr = np.cross(b - a, c - a)
    dbl = np.linalg.norm(cr, axis=1)
    longest = np.max([np.sum((b - a) ** 2, 1), np.sum((c - b) ** 2, 1), np.sum((a - c) ** 2, 1)], axis=0)
    sliver = dbl <= 1e-9 * longest
    n = np.zeros_like(cr)
    n[~sliver] = cr[~sliver] / dbl[~sliver, None]
    if sliver.any():
        nbr_face = face[twin].reshape(-1, 3)  # the triangle across each of the three edges
        for _ in range(3):  # a sliver next to slivers takes the normal once its neighbours have one
            todo = np.flatnonzero(sliver & ~np.any(n != 0, axis=1))
            if todo.size == 0:
                break
            m = n[nbr_face[todo]].sum(axis=1)
            norm = np.linalg.norm(m, axis=1)
            ok = norm > 0
            n[todo[ok]] = m[ok] / norm[ok, None]
        if not np.all(np.any(n != 0, axis=1)):
            raise ValueError("tris: degenerate triangles (zero area) whose normal cannot be inferred")
    return n, 0.5 * dbl


def _edges(v, t):
    """Hull edges (each once): endpoints a→b as they run counter-clockwise in triangle f1, unit direction,
    length, opening angle α = π − interior dihedral angle in [0, π], normals n1, n2 of the two triangles,
    w2 = ê × n1 (so that n2 = cos α n1 + sin α w2) and W = ∫_0^α (cos φ n1 + sin φ w2) dφ."""
    src, dst, face, twin = _half_edges(t, v.shape[0])
    normals, area = _unit_normals(v, t, src, twin, face)
    keep = src < dst
    ia, ib = src[keep], dst[keep]
    n1, n2 = normals[face[keep]], normals[face[twin[keep]]]
    d = v[ib] - v[ia]
    length = np.linalg.norm(d, axis=1)
    e = d / length[:, None]
    w2 = np.cross(e, n1)
    alpha = np.clip(np.arctan2(np.einsum("ij,ij->i", n2, w2), np.einsum("ij,ij->i", n2, n1)), 0.0, math.pi)
    W = np.sin(alpha)[:, None] * n1 + (1.0 - np.cos(alpha))[:, None] * w2
    return dict(ia=ia, ib=ib, e=e, length=length, alpha=alpha, n1=n1, w2=w2, W=W,
                normals=normals, area=area)


def _corner_angles(v, t):
    """Interior angles [t, 3] of each triangle at its three corners."""
    p = v[t]  # [t, 3, 3]
    u = np.roll(p, -1, axis=1) - p  # to the next corner
    w = np.roll(p, 1, axis=1) - p  # to the previous corner
    return np.arctan2(np.linalg.norm(np.cross(u, w), axis=2), np.einsum("ijk,ijk->ij", u, w))


def normal_cones(verts, tris):
    """Normal cones of the vertices of a convex triangle mesh (outward CCW): solid angle Ω [v], first
    moment ∫_Ω u dΩ [v, 3] and second moment ∫_Ω u uᵀ dΩ [v, 3, 3] over each cone's spherical polygon
    (unit sphere). Closed forms (divergence theorem on the unit cone, see the module docstring): exact up
    to rounding, no quadrature. Σ Ω = 4π, Σ ∫u = 0 and Σ ∫u uᵀ = 4π/3 · 1 for a closed convex mesh."""
    v, t = _mesh(verts, tris)
    ed = _edges(v, t)
    return _cones(v, t, ed)


def _cones(v, t, ed):
    nv = v.shape[0]
    omega = 2.0 * math.pi - np.bincount(t.ravel(), weights=_corner_angles(v, t).ravel(), minlength=nv)
    # the side of the cone at edge a→b is the sector between n1 and n2, in the plane ⊥ ê; its outward
    # normal is +ê at vertex a and −ê at vertex b; its first moment (unit radius) is W / 3
    half = 0.5 * ed["alpha"][:, None] * ed["e"]
    U = np.zeros((nv, 3))
    np.add.at(U, ed["ia"], -half)
    np.add.at(U, ed["ib"], half)
    We = ed["W"][:, :, None] * ed["e"][:, None, :] / 3.0
    T = np.zeros((nv, 3, 3))
    np.add.at(T, ed["ia"], -We)
    np.add.at(T, ed["ib"], We)
    T = 0.5 * (T + T.transpose(0, 2, 1)) + (omega / 3.0)[:, None, None] * np.eye(3)
    return omega, U, T


def _outer(a, b):
    return a[:, :, None] * b[:, None, :]


def _simplex_second(pts, measure, dim):
    """∫ x xᵀ over simplices with vertices pts [k, dim+1, 3] of measure [k] (area or volume)."""
    s = pts.sum(axis=1)
    return (measure / ((dim + 1) * (dim + 2)))[:, None, None] * (
        np.einsum("kia,kib->kab", pts, pts) + _outer(s, s))


# ---------------------------------------------------------------------------------------------------
# mass properties
# ---------------------------------------------------------------------------------------------------

def mass_properties(verts, tris, r: float = 0.0) -> dict:
    """Exact volume, centroid [3], inertia [3, 3] (about the centroid, unit density) and surface of the
    rounded body core ⊕ B(r); ``verts`` [v, 3], ``tris`` [t, 3] the outward CCW hull mesh; see the module
    docstring. Also returns the Steiner coefficients ``core_volume``, ``core_surface`` and
    ``mean_curvature_integral``."""
    v, t = _mesh(verts, tris)
    r = float(r)
    if not (math.isfinite(r) and r >= 0.0):
        raise ValueError(f"r = {r!r}: must be a finite number in [0, inf)")
    o = v.mean(axis=0)  # moments about the vertex mean (an interior point): less cancellation
    v = v - o
    ed = _edges(v, t)
    n, area = ed["normals"], ed["area"]
    tri = v[t]  # [t, 3, 3]

    # core: tetrahedra (o, a, b, c), o = 0
    vol_t = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    pts = np.concatenate([np.zeros((t.shape[0], 1, 3)), tri], axis=1)
    V0 = vol_t.sum()
    if not V0 > 0.0:
        raise ValueError(f"volume = {V0!r}: the core mesh must enclose a positive volume (outward CCW)")
    S0 = area.sum()
    m = (vol_t[:, None] * tri.sum(axis=1)).sum(axis=0) / 4.0
    J = _simplex_second(pts, vol_t, 3).sum(axis=0)
    M = 0.5 * np.sum(ed["length"] * ed["alpha"])
    V = V0
    surface = S0

    if r > 0.0:
        # face prisms: {p + s n : p in triangle, 0 ≤ s ≤ r}
        g = tri.mean(axis=1)
        An = area[:, None] * n
        V += r * S0
        m += r * (area[:, None] * g).sum(0) + 0.5 * r * r * An.sum(0)
        J += (r * _simplex_second(tri, area, 2).sum(0)
              + 0.5 * r * r * (_outer(area[:, None] * g, n) + _outer(n, area[:, None] * g)).sum(0)
              + r ** 3 / 3.0 * _outer(An, n).sum(0))

        # edge wedges: {a + s ê + ρ (cos φ n1 + sin φ w2) : 0 ≤ s ≤ L, 0 ≤ ρ ≤ r, 0 ≤ φ ≤ α}
        a, e, L, al, n1, w2, W = (v[ed["ia"]], ed["e"], ed["length"], ed["alpha"], ed["n1"], ed["w2"],
                                  ed["W"])
        P = L[:, None] * a + 0.5 * (L * L)[:, None] * e  # ∫_0^L (a + s ê) ds
        Q = (L[:, None, None] * _outer(a, a) + 0.5 * (L * L)[:, None, None] * (_outer(a, e) + _outer(e, a))
             + (L ** 3 / 3.0)[:, None, None] * _outer(e, e))  # ∫_0^L (a + s ê)(a + s ê)ᵀ ds
        c2 = al / 2 + np.sin(2 * al) / 4  # ∫ cos²φ
        s2 = al / 2 - np.sin(2 * al) / 4  # ∫ sin²φ
        sc = np.sin(al) ** 2 / 2  # ∫ sin φ cos φ
        K = (c2[:, None, None] * _outer(n1, n1) + s2[:, None, None] * _outer(w2, w2)
             + sc[:, None, None] * (_outer(n1, w2) + _outer(w2, n1)))  # ∫_0^α u uᵀ dφ
        V += r * r * M
        m += (0.5 * r * r * al[:, None] * P + (r ** 3 / 3.0) * L[:, None] * W).sum(0)
        J += (0.5 * r * r * al[:, None, None] * Q + (r ** 3 / 3.0) * (_outer(P, W) + _outer(W, P))
              + (r ** 4 / 4.0) * L[:, None, None] * K).sum(0)

        # vertex cones: {p + ρ u : u in Ω_p, 0 ≤ ρ ≤ r}; ∫ρ²dρ = r³/3, ∫ρ³ = r⁴/4, ∫ρ⁴ = r⁵/5
        omega, U, T = _cones(v, t, ed)
        vc = r ** 3 / 3.0 * omega
        V += vc.sum()
        m += (vc[:, None] * v).sum(0) + r ** 4 / 4.0 * U.sum(0)
        J += ((vc[:, None, None] * _outer(v, v)).sum(0) + r ** 4 / 4.0 * (_outer(v, U) + _outer(U, v)).sum(0)
              + r ** 5 / 5.0 * T.sum(0))
        surface = S0 + r * 2.0 * M + r * r * omega.sum()

    c = m / V
    C = J - V * np.outer(c, c)  # ∫ (x − c)(x − c)ᵀ
    C = 0.5 * (C + C.T)
    inertia = np.trace(C) * np.eye(3) - C
    return dict(volume=float(V), centroid=c + o, inertia=inertia, surface=float(surface),
                core_volume=float(V0), core_surface=float(S0), mean_curvature_integral=float(M))


# ---------------------------------------------------------------------------------------------------
# descriptors (Section 2.3)
# ---------------------------------------------------------------------------------------------------

def principal_dimensions(verts, r: float, axes=None) -> tuple[float, float, float]:
    """(L1, L2, L3), L1 ≥ L2 ≥ L3: widths of the rounded body core ⊕ B(r) along the unit axes given as the
    COLUMNS of ``axes`` [3, 3] (e.g. the eigenvectors from numpy.linalg.eigh of the inertia tensor;
    default: the coordinate axes, i.e. ``verts`` already in the principal frame).
    Width along u = max v·u − min v·u + 2r."""
    v = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    ax = np.eye(3) if axes is None else np.asarray(axes, dtype=np.float64).reshape(3, 3)
    ax = ax / np.linalg.norm(ax, axis=0)
    p = v @ ax
    w = p.max(axis=0) - p.min(axis=0) + 2.0 * float(r)
    L1, L2, L3 = np.sort(w)[::-1]
    return float(L1), float(L2), float(L3)


def aspect_ratio(dims) -> float:
    """L1 / L2 (Section 2.3: largest over middle principal dimension)."""
    L1, L2 = float(dims[0]), float(dims[1])
    return L1 / L2


def sphericity(volume: float, surface: float) -> float:
    """True sphericity ψ = S_sphere / S_particle (Eq. 10), S_sphere = surface of the sphere of the same
    volume: (36 π V²)^(1/3)."""
    return float((36.0 * math.pi * volume * volume) ** (1.0 / 3.0) / surface)  # Eq. 10


# ---------------------------------------------------------------------------------------------------
# templates
# ---------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Polyhedron:
    """One template shape at unit scale (see the module docstring and ShapeTable.of):

    ``verts`` [v, 3] core vertices in the principal frame, ``tris`` [t, 3] local indices (outward CCW),
    ``rounding`` = sweep radius at unit scale = relative rounding, ``volume`` (4/3 π), ``inertia`` [3]
    principal moments (unit density, ascending), ``dims`` (L1, L2, L3), ``aspect_ratio`` L1/L2,
    ``sphericity`` ψ (Eq. 10), ``surface`` of the rounded body, ``meta`` free-form provenance."""

    name: str
    verts: np.ndarray
    tris: np.ndarray
    rounding: float
    volume: float
    inertia: np.ndarray
    dims: tuple
    aspect_ratio: float
    sphericity: float
    surface: float
    meta: dict = field(default_factory=dict)

    def with_rounding(self, new_rounding: float) -> "Polyhedron":
        """The same core shape with relative rounding ``new_rounding``, renormalised (Fig. 9)."""
        return polyhedron(self.verts, new_rounding, name=self.name, meta=self.meta)

    def descriptors(self) -> dict:
        """Plain-number descriptors: n_vertices, n_facets (triangles), L1, L2, L3, aspect_ratio,
        sphericity, rounding, volume, surface."""
        L1, L2, L3 = self.dims
        return dict(n_vertices=int(self.verts.shape[0]), n_facets=int(self.tris.shape[0]),
                    L1=float(L1), L2=float(L2), L3=float(L3), aspect_ratio=float(self.aspect_ratio),
                    sphericity=float(self.sphericity), rounding=float(self.rounding),
                    volume=float(self.volume), surface=float(self.surface))


def _check_rounding(rounding) -> float:
    ok = isinstance(rounding, (int, float, np.integer, np.floating)) and not isinstance(rounding, bool)
    if not ok or not (0.0 < float(rounding) < 1.0):  # also rejects NaN
        shown = rounding.item() if isinstance(rounding, np.generic) else rounding
        raise ValueError(f"rounding = {shown!r}: must be in (0, 1) (sweep radius / volume-equivalent "
                         "radius of the rounded body)")
    return float(rounding)


def _check_points(points) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("points: must be an [m, 3] array of numbers") from None
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points: shape {p.shape}: must be [m, 3] with m ≥ 4")
    bad = ~np.isfinite(p)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"points[{i}, {j}] = {float(p[i, j])!r}: must be finite")
    if p.shape[0] < 4:
        raise ValueError(f"points: {p.shape[0]} points: a convex polyhedron needs at least 4 non-coplanar "
                         "vertices")
    return p


def _inside_count(points, v, t, rel=1e-8) -> int:
    """Number of ``points`` strictly inside the hull (v, t) by more than rel × its diameter."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=1)
    ok = nn > 0
    n, a = n[ok] / nn[ok, None], a[ok]
    dist = (points @ n.T - np.einsum("ij,ij->i", n, a)[None, :]).max(axis=1)  # signed distance to hull
    return int(np.count_nonzero(dist < -rel * np.ptp(v, axis=0).max()))


def _core_scale(V0, S0, M, r) -> float:
    """c > 0 with V0 c³ + S0 r c² + M r² c + 4/3 π r³ = 4/3 π (Steiner, monotone increasing in c).
    Newton from c_hi = (4/3 π / V0)^(1/3) (where V(c_hi) ≥ 4/3 π) decreases monotonically to the root:
    the cubic is increasing and convex on c > 0."""
    target = _FOUR_THIRDS_PI * (1.0 - r ** 3)
    f = lambda c: ((V0 * c + S0 * r) * c + M * r * r) * c - target  # noqa: E731
    df = lambda c: (3.0 * V0 * c + 2.0 * S0 * r) * c + M * r * r  # noqa: E731
    c = (_FOUR_THIRDS_PI / V0) ** (1.0 / 3.0)
    for _ in range(200):
        step = f(c) / df(c)
        c_new = c - step
        if not c_new < c:  # monotone sequence stopped decreasing: converged to rounding
            break
        c = c_new
        if step <= 1e-16 * c:
            break
    return float(c)


def _frame(I, pts):
    """Right-handed principal axes (columns) of the inertia tensor I [3, 3], ascending moments.
    If I is already diagonal (to 1e-12 relative) the coordinate axes are kept (sorted), so a template
    re-derived from its own vertices is unchanged. Signs: axes 1 and 2 point to the side where the
    vertices ``pts`` (relative to the centroid) have positive third moment Σ (p·a)³ (if that is
    significant), else their largest component is positive; axis 3 = axis 1 × axis 2."""
    d = np.diag(I)
    off = np.abs(I - np.diag(d)).max()
    if off <= 1e-12 * np.abs(d).max():
        E = np.eye(3)[:, np.argsort(d, kind="stable")]
        w = np.sort(d, kind="stable")
    else:
        w, E = np.linalg.eigh(I)
    for k in (0, 1):
        a = E[:, k]
        proj = pts @ a
        s3, s3abs = np.sum(proj ** 3), np.sum(np.abs(proj) ** 3)
        sign = np.sign(s3) if abs(s3) > 1e-9 * s3abs else np.sign(a[np.argmax(np.abs(a))])
        E[:, k] = a * (sign if sign != 0 else 1.0)
    E[:, 2] = np.cross(E[:, 0], E[:, 1])
    return w, E


def polyhedron(points, rounding, name: str = "", convex_hull: bool = True,
               meta: dict | None = None) -> Polyhedron:
    """A unit-scale template from core ``points`` [m, 3] (any position, orientation and scale) and the
    relative ``rounding`` in (0, 1). The core is the convex hull of ``points``; with ``convex_hull=False``
    points strictly inside the hull are an error (the input was meant to be convex). The core is scaled so
    that the rounded body c·core ⊕ B(rounding) has volume 4/3 π, centred on the rounded body's centroid
    and rotated into its principal frame (I1 ≤ I2 ≤ I3, right-handed, deterministic signs)."""
    r = _check_rounding(rounding)
    if not isinstance(name, str):
        raise ValueError(f"name = {name!r}: must be a string")
    p = _check_points(points)
    v, t = hull(p)
    if not convex_hull:
        k = _inside_count(p, v, t)
        if k:
            raise ValueError(f"shape {name!r}: {k} of {p.shape[0]} points lie strictly inside the convex hull "
                             "(the input is not convex); pass --hull (convex_hull=True) to use the hull")
    v = v - v.mean(axis=0)
    v = v / np.abs(v).max()  # O(1) coordinates before solving for the scale
    mp = mass_properties(v, t, 0.0)
    c = _core_scale(mp["core_volume"], mp["core_surface"], mp["mean_curvature_integral"], r)
    v = c * v
    mp = mass_properties(v, t, r)  # sweep radius r = rounding: the margin d_r of Eq. 1 at unit scale
    v = v - mp["centroid"]
    _, E = _frame(mp["inertia"], v)
    v = v @ E  # body coordinates: x_world = E x_body
    # recompute everything in the final frame (the rotation and shift are exact up to rounding)
    mp = mass_properties(v, t, r)
    I = mp["inertia"]
    inertia = np.diag(I).copy()
    dims = principal_dimensions(v, r)
    v.setflags(write=False)
    t = np.ascontiguousarray(t, dtype=np.int32)
    t.setflags(write=False)
    inertia.setflags(write=False)
    return Polyhedron(name=name, verts=v, tris=t, rounding=r, volume=mp["volume"], inertia=inertia, dims=dims,
                      aspect_ratio=aspect_ratio(dims), sphericity=sphericity(mp["volume"], mp["surface"]),
                      surface=mp["surface"], meta=dict(meta or {}))
