"""Rigid planar walls of any orientation with a prescribed velocity.

A wall is the half-space boundary {x : (x − point)·normal = 0}; bodies live on the side the unit
``normal`` points to. Arrays (SI): ``point`` [w, 3] m, ``normal`` [w, 3], ``vel`` [w, 3] m/s,
``mu`` [w] and ``mu_r`` [w] (friction and rolling friction of the wall contacts). After each step
``force`` [w, 3] (N) holds the total force the bodies exert on each wall and ``stiffness`` [w] (N/m)
the sum of its contacts' normal stiffnesses, the quantity a stress servo divides by.

Walls are named (``names``); use :meth:`Walls.index` rather than relying on the order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from grainlab.validate import check_number, check_vector

BOX_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+")


@dataclass
class Walls:
    point: np.ndarray
    normal: np.ndarray
    vel: np.ndarray
    mu: np.ndarray
    mu_r: np.ndarray
    names: list = field(default_factory=list)
    force: np.ndarray = None
    stiffness: np.ndarray = None

    def __post_init__(self):
        w = self.point.shape[0]
        if self.force is None:
            self.force = np.zeros((w, 3))
        if self.stiffness is None:
            self.stiffness = np.zeros(w)
        if len(self.names) != w or len(set(self.names)) != w:
            raise ValueError(f"walls: names {self.names!r} must be {w} distinct names")

    @property
    def n(self) -> int:
        return self.point.shape[0]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"wall {name!r}: no such wall; walls are {', '.join(self.names)}") from None

    def box_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the walls named x-, y-, z- and x+, y+, z+ (a box made by :func:`box`)."""
        if not hasattr(self, "_box_index"):
            self._box_index = (np.array([self.index(f"{a}-") for a in "xyz"]),
                               np.array([self.index(f"{a}+") for a in "xyz"]))
        return self._box_index

    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.point, self.normal, self.vel, self.mu, self.mu_r, self.force,
                                      self.stiffness))

    def check_not_overlapping(self) -> None:
        """Facing walls (antiparallel normals) must leave room between them."""
        for a in range(self.n):
            for b in range(a + 1, self.n):
                if np.dot(self.normal[a], self.normal[b]) < -1.0 + 1e-9:
                    gap = float(np.dot(self.point[b] - self.point[a], self.normal[a]))
                    if gap <= 0.0:
                        raise ValueError(f"walls {self.names[a]!r} and {self.names[b]!r} overlap: gap = {gap:g} m, "
                                         "must be > 0")

    def advance(self, dt: float) -> None:
        move(self.point, self.vel, dt)


@njit(cache=True)
def move(point, vel, dt):
    for w in range(point.shape[0]):
        for a in range(3):
            point[w, a] += vel[w, a] * dt


@njit(cache=True)
def wall_shift(point, ref, normal):
    """Largest normal displacement of a wall since ``ref``, m."""
    out = 0.0
    for w in range(point.shape[0]):
        out = max(out, abs((point[w, 0] - ref[w, 0]) * normal[w, 0] + (point[w, 1] - ref[w, 1]) * normal[w, 1]
                           + (point[w, 2] - ref[w, 2]) * normal[w, 2]))
    return out


# drives of the box walls (``lo``, ``hi``: the walls x-, y-, z- and x+, y+, z+, :meth:`Walls.box_index`)
@njit(cache=True)
def set_axial(vel, lo, hi, v):
    """The z walls close at ±v (m/s): the imposed axial strain rate."""
    vel[lo[2], 0], vel[lo[2], 1], vel[lo[2], 2] = 0.0, 0.0, v
    vel[hi[2], 0], vel[hi[2], 1], vel[hi[2], 2] = 0.0, 0.0, -v


@njit(cache=True)
def constant_volume(vel, point, lo, hi, v, dt, volume0):
    """Axial walls at ±v; lateral walls moved so that Lx·Ly·Lz stays V0 after this step, each of the two
    walls of an axis taking half."""
    set_axial(vel, lo, hi, v)
    ex = point[hi[0], 0] - point[lo[0], 0]
    ey = point[hi[1], 1] - point[lo[1], 1]
    lz = point[hi[2], 2] - point[lo[2], 2] - 2.0 * v * dt
    scale = math.sqrt(volume0 / (lz * ex * ey))
    for axis, e in ((0, ex), (1, ey)):
        u = 0.5 * e * (scale - 1.0) / dt
        for a in range(3):
            vel[lo[axis], a] = 0.0
            vel[hi[axis], a] = 0.0
        vel[lo[axis], axis] = -u
        vel[hi[axis], axis] = u


def walls(points, normals, names, vel=None, mu: float = 0.6, mu_r: float = 0.38) -> Walls:
    """Build a set of walls; ``normals`` are normalised, and each points towards the bodies."""
    w = len(names)
    if w == 0:
        z = np.zeros((0, 3))
        return Walls(z, z.copy(), z.copy(), np.zeros(0), np.zeros(0), [])
    pt = np.array([check_vector(f"wall {names[k]!r} point", points[k]) for k in range(w)])
    nm = np.array([check_vector(f"wall {names[k]!r} normal", normals[k], unit=True) for k in range(w)])
    v = np.zeros((w, 3)) if vel is None else np.array([check_vector(f"wall {names[k]!r} velocity", vel[k])
                                                        for k in range(w)])
    wl = Walls(pt, nm, v,
               np.full(w, check_number("wall mu", mu, 0.0, None)),
               np.full(w, check_number("wall mu_r", mu_r, 0.0, None)),
               list(names))
    wl.check_not_overlapping()
    return wl


def box(lo, hi, mu: float = 0.6, mu_r: float = 0.38) -> Walls:
    """Six axis-aligned walls enclosing [lo, hi], named ``x-, x+, y-, y+, z-, z+``."""
    lo = check_vector("box lo", lo)
    hi = check_vector("box hi", hi)
    points, normals = [], []
    for axis in range(3):
        for side, p in ((1.0, lo), (-1.0, hi)):
            pt = np.zeros(3)
            pt[axis] = p[axis]
            nm = np.zeros(3)
            nm[axis] = side
            points.append(pt)
            normals.append(nm)
    return walls(points, normals, BOX_NAMES, mu=mu, mu_r=mu_r)


def box_corners(wl: Walls) -> tuple[np.ndarray, np.ndarray]:
    """Corners (lo [3], hi [3]) (m) of an axis-aligned box made by :func:`box`."""
    lo, hi = wl.box_index()
    return wl.point[lo, [0, 1, 2]], wl.point[hi, [0, 1, 2]]


def box_extent(wl: Walls) -> np.ndarray:
    """Edge lengths [3] (m) of an axis-aligned box made by :func:`box`."""
    lo, hi = box_corners(wl)
    return hi - lo


def box_face_areas(wl: Walls) -> np.ndarray:
    """Area [w] (m²) of each face of an axis-aligned box made by :func:`box`."""
    e = box_extent(wl)
    per_axis = np.array([e[1] * e[2], e[0] * e[2], e[0] * e[1]])
    return per_axis[np.argmax(np.abs(wl.normal), axis=1)]
