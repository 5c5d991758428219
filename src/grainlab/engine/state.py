"""Particle state as structure-of-arrays.

Every body, whatever its shape, carries the same rows (SI units):

=============  ========  =====================================================
field          shape     meaning
=============  ========  =====================================================
``pos``        [n, 3]    centre of mass, m
``vel``        [n, 3]    velocity, m/s (leapfrog: at the half step)
``quat``       [n, 4]    orientation quaternion (w, x, y, z), body → world
``omega``      [n, 3]    angular velocity in the world frame, rad/s (leapfrog: at the half step)
``angmom``     [n, 3]    angular momentum in the world frame, kg·m²/s (half step; non-spheres only)
``force``      [n, 3]    resultant force of the last step, N (gravity included)
``torque``     [n, 3]    resultant torque of the last step, N·m
``mass``       [n]       kg
``inertia``    [n, 3]    principal moments of inertia (body frame), kg·m²
``radius``     [n]       radius; the bounding radius for non-spheres, m
``size``       [n]       radius of the volume-equivalent sphere (PFC's size; = radius for spheres), m
``kind``       [n]       shape kind (:data:`SPHERE`, :data:`POLYHEDRON`)
``shape``      [n]       index into the shape table of the kind (0 for spheres)
``material``   [n]       material id
``id``         [n]       stable body id (survives spatial re-ordering)
``mass_scale`` [n]       inertial mass factor (density scaling), ≥ 1
=============  ========  =====================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grainlab.validate import check_array_finite, check_positive_array
from grainlab.engine import quaternion

SPHERE = np.int8(0)
POLYHEDRON = np.int8(1)


@dataclass
class Particles:
    pos: np.ndarray
    vel: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    angmom: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    radius: np.ndarray
    size: np.ndarray
    kind: np.ndarray
    shape: np.ndarray
    material: np.ndarray
    id: np.ndarray
    mass_scale: np.ndarray

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    def nbytes(self) -> int:
        return sum(getattr(self, f).nbytes for f in self.__dataclass_fields__)

    def volume(self) -> np.ndarray:
        """Solid volume of each body, m³: 4/3 π size³ (shape templates have unit volume-equivalent radius)."""
        return 4.0 / 3.0 * np.pi * self.size**3

    def scale(self, s: float) -> None:
        """Grow every body about its centre by the factor ``s`` (density kept)."""
        self.radius *= s
        self.size *= s
        self.mass *= s**3
        self.inertia *= s**5
        self.angmom *= s**5


def spheres(pos, radius, density: float = 2650.0, vel=None, omega=None, material=None) -> Particles:
    """Build a sphere assembly.

    ``pos`` [n, 3] m, ``radius`` [n] m, ``density`` kg/m³ (scalar or [n]).
    """
    pos = np.array(pos, dtype=np.float64, order="C").reshape(-1, 3)
    n = pos.shape[0]
    radius = np.array(radius, dtype=np.float64).reshape(-1)
    if radius.shape[0] != n:
        raise ValueError(f"radius: {radius.shape[0]} values for {n} positions; give one radius per sphere")
    check_array_finite("pos", pos)
    check_positive_array("radius", radius)
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)).copy()
    check_positive_array("density", rho)
    mass = rho * 4.0 / 3.0 * np.pi * radius**3
    inertia = np.repeat((0.4 * mass * radius**2)[:, None], 3, axis=1)
    quat = np.zeros((n, 4))
    quat[:, 0] = 1.0
    p = Particles(
        pos=pos,
        vel=np.zeros((n, 3)) if vel is None else np.array(vel, dtype=np.float64).reshape(n, 3),
        quat=quat,
        omega=np.zeros((n, 3)) if omega is None else np.array(omega, dtype=np.float64).reshape(n, 3),
        angmom=np.zeros((n, 3)),
        force=np.zeros((n, 3)),
        torque=np.zeros((n, 3)),
        mass=mass,
        inertia=inertia,
        radius=radius,
        size=radius.copy(),
        kind=np.full(n, SPHERE, dtype=np.int8),
        shape=np.zeros(n, dtype=np.int32),
        material=np.zeros(n, dtype=np.int32) if material is None else np.asarray(material, dtype=np.int32),
        id=np.arange(n, dtype=np.int64),
        mass_scale=np.ones(n),
    )
    check_array_finite("vel", p.vel)
    check_array_finite("omega", p.omega)
    return p


def polyhedra(pos, size, shape, table, density: float = 2650.0, quat=None, vel=None, omega=None,
              material=None) -> Particles:
    """Build an assembly of rounded polyhedra.

    ``pos`` [n, 3] m (centroids), ``size`` [n] m (volume-equivalent radii), ``shape`` [n] rows of the
    :class:`grainlab.shapes.table.ShapeTable` ``table``, ``quat`` [n, 4] (w, x, y, z) body → world
    (default: identity), ``density`` kg/m³ (scalar or [n]). The angular momentum starts from ``omega``.
    """
    pos = np.array(pos, dtype=np.float64, order="C").reshape(-1, 3)
    n = pos.shape[0]
    size = np.array(size, dtype=np.float64).reshape(-1)
    shape = np.array(shape, dtype=np.int32).reshape(-1)
    if size.shape[0] != n or shape.shape[0] != n:
        raise ValueError(f"size, shape: {size.shape[0]} and {shape.shape[0]} values for {n} positions; give one "
                         "of each per body")
    check_array_finite("pos", pos)
    check_positive_array("size", size)
    if n and (shape.min() < 0 or shape.max() >= table.n):
        raise ValueError(f"shape: indices must be in [0, {table.n - 1}] (the shape table has {table.n} shapes)")
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)).copy()
    check_positive_array("density", rho)
    if quat is None:
        quat = np.zeros((n, 4))
        quat[:, 0] = 1.0
    quat = np.array(quat, dtype=np.float64).reshape(n, 4)
    check_array_finite("quat", quat)
    norm = np.linalg.norm(quat, axis=1)
    if n and norm.min() == 0.0:
        raise ValueError("quat: zero quaternion; orientations must be non-zero (w, x, y, z)")
    off = np.abs(norm - 1.0) > 1e-12  # unit quaternions (a stored state) are kept to the bit
    quat[off] /= norm[off, None]
    mass = rho * size**3 * table.volume[shape]
    inertia = (rho * size**5)[:, None] * table.inertia[shape]
    omega = np.zeros((n, 3)) if omega is None else np.array(omega, dtype=np.float64).reshape(n, 3)
    check_array_finite("omega", omega)
    p = Particles(
        pos=pos,
        vel=np.zeros((n, 3)) if vel is None else np.array(vel, dtype=np.float64).reshape(n, 3),
        quat=quat,
        omega=omega,
        angmom=world_angmom(quat, inertia, omega),
        force=np.zeros((n, 3)),
        torque=np.zeros((n, 3)),
        mass=mass,
        inertia=inertia,
        radius=size * table.bound[shape],
        size=size,
        kind=np.full(n, POLYHEDRON, dtype=np.int8),
        shape=shape,
        material=np.zeros(n, dtype=np.int32) if material is None else np.asarray(material, dtype=np.int32),
        id=np.arange(n, dtype=np.int64),
        mass_scale=np.ones(n),
    )
    check_array_finite("vel", p.vel)
    return p




def world_angmom(quat, inertia, omega) -> np.ndarray:
    """L = Q diag(I) Qᵀ ω per body [n, 3] (world frame)."""
    q = quaternion.rotation_matrices(quat)
    body = np.einsum("nji,nj->ni", q, omega) * inertia
    return np.einsum("nij,nj->ni", q, body)


def spatial_order(pos: np.ndarray, cell: float) -> np.ndarray:
    """Permutation that sorts bodies by cell along a Z-order (Morton) curve.

    Neighbouring bodies then sit close in memory, which keeps the contact loops in cache for large N.
    """
    lo = pos.min(axis=0)
    ijk = np.floor((pos - lo) / cell).astype(np.int64)
    ijk = np.clip(ijk, 0, (1 << 21) - 1)
    code = np.zeros(pos.shape[0], dtype=np.int64)
    for bit in range(21):
        for axis in range(3):
            code |= ((ijk[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")
