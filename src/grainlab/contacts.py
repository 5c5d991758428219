"""Persistent contact store: neighbour pairs, their history and the per-body adjacency.

Two lists, one per pair kind (sphere–sphere, sphere–wall); polyhedron kinds add lists of their own.
Each list row is a Verlet neighbour pair; it is a *contact* while its bodies overlap. History rows
(``fs`` [m, 3] N, ``mom`` [m, 3] N·m, acting on the first body) are zeroed when the contact opens and
carried over, by key, when the lists are rebuilt. Outputs of the last step: ``f`` [m, 3] force on the
first body (N) and ``c`` [m, 3] contact point (m).

Polyhedron lists also carry the narrow phase's warm start, by key like the history: ``nrm`` [m, 3] the
last normal, ``hint`` [m, 2] the last support vertices (global rows of the shape table), ``gap`` [m] a
lower bound of the rounded bodies' separation (m; 0 in contact and after a rebuild), and output ``ov`` [m]
the overlap of the last step (m, < 0 apart) and ``cn`` [m, 3] its contact normal; wall rows: ``whint`` [mw] and ``wov`` [mw]. Sphere lists
keep these at zero length.

``adj_start`` [n+1] / ``adj`` [2m] list, for each body, the pair rows it belongs to: entry e ≥ 0 means
row e with the body first, e < 0 row −e−1 with the body second. Wall rows are sorted by body, so
``wall_start`` [n+1] delimits each body's rows. The gather loops that sum forces per body follow this
fixed order, which makes the sums bit-identical whatever the thread count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .broadphase import neighbour_pairs, wall_pairs


def _zeros3(m):
    return np.zeros((m, 3))


@dataclass
class ContactStore:
    pi: np.ndarray
    pj: np.ndarray
    fs: np.ndarray
    mom: np.ndarray
    f: np.ndarray
    c: np.ndarray
    adj_start: np.ndarray
    adj: np.ndarray
    wp: np.ndarray
    ww: np.ndarray
    wfs: np.ndarray
    wmom: np.ndarray
    wf: np.ndarray
    wc: np.ndarray
    wkn: np.ndarray
    wall_start: np.ndarray
    cached: bool = False
    nrm: np.ndarray = None
    hint: np.ndarray = None
    gap: np.ndarray = None
    ov: np.ndarray = None
    cn: np.ndarray = None
    whint: np.ndarray = None
    wov: np.ndarray = None

    @classmethod
    def empty(cls, n: int, cached: bool = False) -> "ContactStore":
        e = np.empty(0, np.int32)
        z = np.zeros(n + 1, np.int64)
        return cls(e, e, _zeros3(0), _zeros3(0), _zeros3(0), _zeros3(0), z, np.empty(0, np.int32),
                   e, e, _zeros3(0), _zeros3(0), _zeros3(0), _zeros3(0), np.zeros(0), z.copy(), cached,
                   _zeros3(0), np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0), _zeros3(0), np.zeros(0, np.int64),
                   np.zeros(0))

    @property
    def n_pairs(self) -> int:
        return self.pi.shape[0]

    def nbytes(self) -> int:
        return sum(getattr(self, f).nbytes for f in self.__dataclass_fields__ if f != "cached")

    def _drop_outputs(self) -> None:
        """Release the per-step outputs before a rebuild allocates new lists (lower peak memory)."""
        self.f = self.c = self.adj = None

    def rebuild(self, pos, radius, skin, wall_point, wall_normal) -> None:
        """New neighbour lists; the history of pairs present in both lists is kept."""
        n = pos.shape[0]
        self._drop_outputs()
        pi, pj = neighbour_pairs(pos, radius, skin)
        m = pi.shape[0]
        if self.cached:
            fs, mom, self.nrm, self.hint = _carry(
                self.pi, self.pj, [self.fs, self.mom, self.nrm, self.hint],
                [_zeros3(m), _zeros3(m), _zeros3(m), np.full((m, 2), -1, np.int64)], pi, pj, n)
            self.gap = np.zeros(m)  # bodies may have been resized since (growth compaction): query afresh
            self.ov = np.zeros(m)
            self.cn = _zeros3(m)
        else:
            fs, mom = _carry(self.pi, self.pj, [self.fs, self.mom], [_zeros3(m), _zeros3(m)], pi, pj, n)
        self.pi, self.pj, self.fs, self.mom = pi, pj, fs, mom
        self.f, self.c = _zeros3(m), _zeros3(m)  # outputs: refilled by the next step
        self.adj_start, self.adj = _adjacency(pi, pj, n)
        self.rebuild_walls(pos, radius, skin, wall_point, wall_normal)

    def rebuild_walls(self, pos, radius, skin, wall_point, wall_normal) -> None:
        """New body–wall list with margin 2·skin: bodies move at most one skin between two such rebuilds
        (half a skin on either side of the last full rebuild) and walls half a skin."""
        n = pos.shape[0]
        self.wf = self.wc = self.wkn = None
        wp, ww = wall_pairs(pos, radius, 2.0 * skin, wall_point, wall_normal)
        nw = wall_point.shape[0]
        m = wp.shape[0]
        if self.cached:
            self.wfs, self.wmom, self.whint = _carry(self.wp, self.ww, [self.wfs, self.wmom, self.whint],
                                                     [_zeros3(m), _zeros3(m), np.full(m, -1, np.int64)], wp, ww, nw)
            self.wov = np.zeros(m)
        else:
            self.wfs, self.wmom = _carry(self.wp, self.ww, [self.wfs, self.wmom], [_zeros3(m), _zeros3(m)], wp, ww, nw)
        self.wp, self.ww = wp, ww
        self.wf, self.wc, self.wkn = _zeros3(wp.shape[0]), _zeros3(wp.shape[0]), np.zeros(wp.shape[0])
        self.wall_start = np.searchsorted(wp, np.arange(n + 1)).astype(np.int64)


def _carry(old_a, old_b, old_rows, new_rows, a, b, nb):
    """Rows of the new list (a, b) (``new_rows``, filled with their defaults), copied from ``old_rows``
    where the key (a, b) matches."""
    if old_a.shape[0] and a.shape[0]:
        old_key = old_a.astype(np.int64) * nb + old_b
        key = a.astype(np.int64) * nb + b
        k = np.minimum(np.searchsorted(old_key, key), old_key.shape[0] - 1)
        hit = old_key[k] == key
        for old, new in zip(old_rows, new_rows):
            new[hit] = old[k[hit]]
    return new_rows


@njit(cache=True)
def _adjacency(pi, pj, n):
    m = pi.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    for k in range(m):
        start[pi[k] + 1] += 1
        start[pj[k] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    fill = start[:-1].copy()
    adj = np.empty(2 * m, dtype=np.int32)
    for k in range(m):
        adj[fill[pi[k]]] = k
        fill[pi[k]] += 1
        adj[fill[pj[k]]] = -k - 1
        fill[pj[k]] += 1
    return start, adj
