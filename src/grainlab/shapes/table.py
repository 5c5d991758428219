"""Convex core shapes and the flat shape table the kernels read.

A rounded convex polyhedron is a convex core polyhedron swept by a sphere of radius ``r`` (Eq. 1).
Templates are stored at unit scale: the *volume-equivalent radius of the rounded body is 1*, the centroid
of the rounded body is the origin and the body frame is its principal frame (inertia diagonal,
I1 ≤ I2 ≤ I3). A body of kind POLYHEDRON with bounding radius R uses template ``shape`` at the scale
``s = R / bound[shape]``: its core vertices are ``x + s·Q·v``, its rounding ``s·rounding``, its
volume-equivalent radius ``s`` (PFC's size), its mass ``ρ·s³·volume`` and its principal inertia
``ρ·s⁵·inertia``.

:class:`ShapeTable` arrays (template k = 0 … S−1; vertex indices are global rows of ``verts``):

=============  ========  ===========================================================================
``verts``      [V, 3]    core vertices, body frame, unit scale
``vstart``     [S+1]     template k owns rows vstart[k] … vstart[k+1]−1 of ``verts``
``nbr``        [E2]      vertex adjacency along hull edges (global vertex indices, each edge twice)
``nstart``     [V+1]     vertex v's neighbours are nbr[nstart[v] … nstart[v+1]−1]
``tris``       [T, 3]    hull triangles (global vertex indices), counter-clockwise seen from outside
``tstart``     [S+1]     template k owns triangle rows tstart[k] … tstart[k+1]−1
``rounding``   [S]       relative rounding: sweep radius / volume-equivalent radius (= absolute at scale 1)
``bound``      [S]       bounding radius of the rounded body at unit scale: max |v| + rounding
``volume``     [S]       volume of the rounded body at unit scale (4/3 π up to the stated error)
``inertia``    [S, 3]    principal moments of the rounded body at unit scale and unit density
=============  ========  ===========================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


class Template(NamedTuple):
    """The fields :meth:`ShapeTable.of` reads (a :class:`grainlab.shapes.polyhedron.Polyhedron` has them too)."""

    name: str
    verts: np.ndarray
    tris: np.ndarray
    rounding: float
    volume: float
    inertia: np.ndarray


@dataclass
class ShapeTable:
    verts: np.ndarray
    vstart: np.ndarray
    nbr: np.ndarray
    nstart: np.ndarray
    tris: np.ndarray
    tstart: np.ndarray
    rounding: np.ndarray
    bound: np.ndarray
    volume: np.ndarray
    inertia: np.ndarray
    names: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.rounding.shape[0]

    @classmethod
    def empty(cls) -> "ShapeTable":
        z3 = np.zeros((0, 3))
        i0 = np.zeros(1, np.int64)
        return cls(z3, i0, np.zeros(0, np.int32), i0.copy(), np.zeros((0, 3), np.int32), i0.copy(),
                   np.zeros(0), np.zeros(0), np.zeros(0), z3.copy(), [])

    @classmethod
    def of(cls, shapes) -> "ShapeTable":
        """Pack templates (objects with ``verts`` [v, 3], ``tris`` [t, 3] local indices, ``rounding``,
        ``volume``, ``inertia`` [3], ``name``), already normalised to unit scale in their principal frame."""
        shapes = list(shapes)
        if not shapes:
            return cls.empty()
        verts, tris, nbr = [], [], []
        vstart, tstart, nstart = [0], [0], [0]
        for s in shapes:
            base = vstart[-1]
            v = np.asarray(s.verts, dtype=np.float64).reshape(-1, 3)
            t = np.asarray(s.tris, dtype=np.int64).reshape(-1, 3)
            ns, nb = adjacency(t, v.shape[0])
            verts.append(v)
            tris.append(t + base)
            nbr.append(nb + base)
            nstart.extend((ns[1:] + nstart[-1]).tolist())
            vstart.append(base + v.shape[0])
            tstart.append(tstart[-1] + t.shape[0])
        verts = np.vstack(verts)
        bound = np.array([np.linalg.norm(verts[vstart[k]:vstart[k + 1]], axis=1).max() + shapes[k].rounding
                          for k in range(len(shapes))])
        return cls(verts, np.array(vstart, np.int64), np.concatenate(nbr).astype(np.int32),
                   np.array(nstart, np.int64), np.vstack(tris).astype(np.int32), np.array(tstart, np.int64),
                   np.array([s.rounding for s in shapes], dtype=np.float64), bound,
                   np.array([s.volume for s in shapes], dtype=np.float64),
                   np.array([np.asarray(s.inertia, dtype=np.float64) for s in shapes]).reshape(-1, 3),
                   [s.name for s in shapes])

    def nbytes(self) -> int:
        return sum(getattr(self, f).nbytes for f in self.__dataclass_fields__ if f != "names")


def adjacency(tris: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex adjacency (CSR: start [nv+1], neighbours) of a closed triangle mesh, neighbours sorted."""
    t = np.asarray(tris, dtype=np.int64)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    e = np.unique(e, axis=0)  # sorted by (vertex, neighbour)
    start = np.searchsorted(e[:, 0], np.arange(nv + 1)).astype(np.int64)
    return start, e[:, 1].astype(np.int32)


def hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``points`` [m, 3]: (vertices [v, 3], triangles [t, 3] local indices, outward CCW).

    Coplanar facets are kept as triangles, so the counts compare with PFC's (Table 2 counts triangles).
    Raises ValueError when the points do not span a volume (fewer than 4 non-coplanar points).
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 4 or not np.all(np.isfinite(pts)):
        raise ValueError(f"shape: {pts.shape[0]} finite vertices; a convex polyhedron needs at least 4 "
                         "non-coplanar vertices")
    try:
        h = ConvexHull(pts)
    except QhullError:
        raise ValueError("shape: the vertices are coplanar or collinear (zero volume); a convex polyhedron "
                         "needs at least 4 non-coplanar vertices") from None
    if h.volume <= 1e-12 * np.ptp(pts, axis=0).max() ** 3:
        raise ValueError(f"shape: the hull has zero volume ({h.volume:.3g}); the vertices must not be coplanar")
    keep = np.unique(h.simplices)
    remap = -np.ones(pts.shape[0], np.int64)
    remap[keep] = np.arange(keep.size)
    tris = remap[h.simplices]
    v = pts[keep]
    # orient every triangle outward: its normal points away from the hull's interior point
    c = v.mean(axis=0)
    a, b, d = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, d - a), a - c) < 0
    tris[flip] = tris[flip][:, [0, 2, 1]]
    return v, tris.astype(np.int32)
