"""The linear contact law with Coulomb friction and rolling resistance (paper Section 2.2, Eqs. 2–9).

Slots, run in this order for each contact: normal (Eqs. 2–3), tangential (Eqs. 4–5), rolling (Eqs. 6–9).
Per-contact history is one flat row: shear force ``fs`` [3] (N) and rolling moment ``m`` [3] (N·m), both
acting on the first body of the pair, expressed in the world frame.

Sign conventions: the contact normal ``n`` points from body 1 to body 2; ``overlap`` > 0 in contact;
relative velocities are those of body 2 with respect to body 1. The force returned acts on body 1.

Walls are bodies of infinite radius. Eq. 3 then gives Kn → 0, so grainlab follows PFC's deformability rule
for ball–facet contacts: the deformable length is the ball radius alone and r = R, hence Kn = Emod·π·R.
It is also the stiffness a sphere meets against its mirror image across the wall: two equal spheres in
series (Eq. 3: Emod·π·R/2 each pair) share the overlap 2δ. Eq. 7 with R2 → ∞ gives Rm = R.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from grainlab.validate import check_number, check_positive


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of the paper's law (Table 3 names).

    emod  : Emod, normalised contact modulus, Pa (Eq. 3), > 0
    kn_ks : Kn/Ks, stiffness ratio, > 0
    mu    : contact friction coefficient μ (Eq. 5), ≥ 0
    mu_r  : rolling friction coefficient μr (Eq. 8), ≥ 0
    """

    emod: float = 450e6
    kn_ks: float = 3.0
    mu: float = 0.6
    mu_r: float = 0.38

    def __post_init__(self):
        check_positive("emod", self.emod)
        check_positive("kn_ks", self.kn_ks)
        check_number("mu", self.mu, 0.0, None)
        check_number("mu_r", self.mu_r, 0.0, None)


@njit(cache=True, inline="always")  # inlined: the blocked sphere law stays vectorisable
def pair_stiffness(emod, kn_ks, r1, r2):
    """Kn, Ks, Kr and Rm of a sphere pair (Eqs. 3, 6, 7)."""
    r = min(r1, r2)
    inv = 1.0 / (r1 + r2)
    kn = emod * math.pi * r * r * inv  # Eq. 3
    ks = kn * (1.0 / kn_ks)  # the reciprocal is loop-invariant: one division per loop, not per contact
    rm = r1 * r2 * inv  # Eq. 7
    return kn, ks, ks * rm * rm, rm  # Eq. 6


@njit(cache=True, inline="always")
def wall_stiffness(emod, kn_ks, r):
    """Kn, Ks, Kr and Rm of a sphere against a wall (R2 → ∞, deformable length R: Kn = Emod·π·R)."""
    kn = emod * math.pi * r
    ks = kn / kn_ks
    return kn, ks, ks * r * r, r


@njit(cache=True, inline="always")
def carry_history(hx, hy, hz, nx, ny, nz, spin):
    """Carry a tangential history vector into the current contact frame.

    Turns it about the normal by the pair's mean spin angle ``spin`` (rad), projects it on the current
    tangent plane and restores its magnitude, so that a rigid rotation of the pair leaves |fs| and |M|
    unchanged (objectivity). Written without branches, like the rest of the law, so that a loop over
    contacts compiles to SIMD code.
    """
    mag2 = hx * hx + hy * hy + hz * hz
    ax = hx + spin * (ny * hz - nz * hy)
    ay = hy + spin * (nz * hx - nx * hz)
    az = hz + spin * (nx * hy - ny * hx)
    d = ax * nx + ay * ny + az * nz
    ax -= d * nx
    ay -= d * ny
    az -= d * nz
    m2 = ax * ax + ay * ay + az * az
    s = math.sqrt(mag2 / m2) if m2 > 0.0 else 0.0
    return ax * s, ay * s, az * s


@njit(cache=True, inline="always")
def cap(hx, hy, hz, limit):
    """Scale a vector back onto the sphere of radius ``limit`` when it lies outside (slip)."""
    m2 = hx * hx + hy * hy + hz * hz
    s = limit / math.sqrt(m2) if m2 > limit * limit else 1.0
    return hx * s, hy * s, hz * s


@njit(cache=True, inline="always")
def linear_rolling(kn, ks, kr, rm, mu, mu_r, overlap, nx, ny, nz, dvx, dvy, dvz, dwx, dwy, dwz, spin, dt,
                   fsx, fsy, fsz, mx, my, mz):
    """One step of the law for one contact.

    dv : relative velocity at the contact point, m/s; dw : relative angular velocity, rad/s;
    spin : mean spin of the pair about n times dt, rad; fs, m : history at the start of the step.
    Returns the force on body 1, the new fs and the new m, flat (9 floats: a flat tuple keeps Numba's
    parallel array analysis happy once inlined); m = 0 when kr = 0 or μr = 0.
    """
    fn = kn * overlap  # Eq. 2, magnitude (compression)
    fsx, fsy, fsz = carry_history(fsx, fsy, fsz, nx, ny, nz, spin)
    vn = dvx * nx + dvy * ny + dvz * nz
    fsx += ks * (dvx - vn * nx) * dt  # Eq. 4: shear increment from the tangential displacement
    fsy += ks * (dvy - vn * ny) * dt
    fsz += ks * (dvz - vn * nz) * dt
    fsx, fsy, fsz = cap(fsx, fsy, fsz, mu * fn)  # Eq. 5
    mx, my, mz = carry_history(mx, my, mz, nx, ny, nz, spin)
    wn = dwx * nx + dwy * ny + dwz * nz
    mx += kr * (dwx - wn * nx) * dt  # Eqs. 8–9: bend increment only, twist removed
    my += kr * (dwy - wn * ny) * dt
    mz += kr * (dwz - wn * nz) * dt
    mx, my, mz = cap(mx, my, mz, mu_r * fn * rm)  # Eq. 8 bound
    on = 1.0 if kr > 0.0 and mu_r > 0.0 else 0.0  # rolling resistance off: no moment
    return -fn * nx + fsx, -fn * ny + fsy, -fn * nz + fsz, fsx, fsy, fsz, on * mx, on * my, on * mz
