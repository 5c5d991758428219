"""Measurements: plain functions of the state (SI units, compression positive).

Each takes the arrays or objects it needs and returns numbers or arrays; they serve as outputs and as
stopping criteria alike.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainlab.engine.state import world_angmom
from grainlab.validate import check_positive
from grainlab.engine.walls import Walls, box_extent, box_face_areas


@njit(cache=True)
def _touching(pos, radius, pi, pj):
    m = pi.shape[0]
    on = np.zeros(m, dtype=np.bool_)
    for k in range(m):
        i = pi[k]
        j = pj[k]
        rs = radius[i] + radius[j]
        d2 = (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 + (pos[j, 2] - pos[i, 2]) ** 2
        on[k] = d2 < rs * rs
    return on


def active_pairs(sim) -> np.ndarray:
    """Boolean mask [m] of the neighbour pairs that are in contact (overlap > 0). Polyhedra: the overlaps
    of the last force evaluation (``contacts.ov``)."""
    p, c = sim.particles, sim.contacts
    if c.cached:
        return c.ov > 0.0
    return _touching(p.pos, p.radius, c.pi, c.pj)


def pair_overlap_ratios(sim) -> tuple[np.ndarray, np.ndarray]:
    """Per neighbour pair [m]: centre distance d (m) and overlap (R1 + R2 − d) / min(R1, R2), < 0 if apart
    (polyhedra: the overlap of the last force evaluation over the smaller volume-equivalent radius)."""
    p, c = sim.particles, sim.contacts
    d = np.linalg.norm(p.pos[c.pj] - p.pos[c.pi], axis=1)
    if c.cached:
        return d, c.ov / np.minimum(p.size[c.pi], p.size[c.pj])
    return d, (p.radius[c.pi] + p.radius[c.pj] - d) / np.minimum(p.radius[c.pi], p.radius[c.pj])


def wall_overlap_ratios(sim) -> np.ndarray:
    """Per body–wall row [mw]: overlap over the body radius, (R − distance) / R, < 0 if apart
    (polyhedra: last overlap over the volume-equivalent radius)."""
    p, c, w = sim.particles, sim.contacts, sim.walls
    if c.cached:
        return c.wov / p.size[c.wp]
    dist = np.einsum("ij,ij->i", p.pos[c.wp] - w.point[c.ww], w.normal[c.ww])
    return (p.radius[c.wp] - dist) / p.radius[c.wp]


def contact_normals(sim) -> np.ndarray:
    """Unit normals [nc, 3] of the particle–particle contacts (from the first body to the second):
    the centre line for spheres, the narrow phase's normal for polyhedra."""
    p, c = sim.particles, sim.contacts
    on = active_pairs(sim)
    if c.cached:
        return c.cn[on]
    d = p.pos[c.pj[on]] - p.pos[c.pi[on]]
    return d / np.linalg.norm(d, axis=1)[:, None] if d.shape[0] else d


def active_wall_contacts(sim) -> np.ndarray:
    """Boolean mask [mw] of the body–wall rows that are in contact."""
    return wall_overlap_ratios(sim) > 0.0


def coordination(sim) -> float:
    """Z = 2 Nc / Nb over particle–particle contacts (Eq. 11)."""
    return 2.0 * int(active_pairs(sim).sum()) / sim.particles.n


def contacts_per_body(sim) -> np.ndarray:
    """Number of particle–particle contacts of each body [n]."""
    c = sim.contacts
    on = active_pairs(sim)
    return (np.bincount(c.pi[on], minlength=sim.particles.n) + np.bincount(c.pj[on], minlength=sim.particles.n))


def mechanical_coordination(sim) -> float:
    """Mechanical coordination without rattlers (Thornton 2000): Zm = (2 Nc − N1) / (Nb − N0 − N1),
    N0 and N1 counting the bodies with zero and one particle–particle contact (wall contacts are not
    counted, as in Eq. 11)."""
    z = contacts_per_body(sim)
    n0 = int((z == 0).sum())
    n1 = int((z == 1).sum())
    denom = sim.particles.n - n0 - n1
    return (int(z.sum()) - n1) / denom if denom > 0 else 0.0


def fabric_tensor(sim) -> np.ndarray:
    """Contact-normal fabric tensor F [3, 3] = (1/Nc) Σ n ⊗ n over particle–particle contacts (Eq. 12)."""
    nrm = contact_normals(sim)
    if nrm.shape[0] == 0:
        return np.zeros((3, 3))
    return nrm.T @ nrm / nrm.shape[0]


def fabric_anisotropy(fabric: np.ndarray, axis: int = 2) -> float:
    """A = 3 (F_aa − F_rr) / (F_aa + 2 F_rr), F_rr the mean of the two other diagonal terms (Eq. 13)."""
    faa = fabric[axis, axis]
    frr = 0.5 * (np.trace(fabric) - faa)
    tr = faa + 2.0 * frr
    return float(3.0 * (faa - frr) / tr) if tr > 0 else 0.0


def solid_volume(particles) -> float:
    return float(particles.volume().sum())


def porosity(particles, volume: float) -> float:
    """n_b = 1 − Σ V_b / V (Eq. 14)."""
    check_positive("volume", volume)
    return 1.0 - solid_volume(particles) / volume


def lens_volume(r1, r2, d):
    """Exact intersection volume of two spheres of radii r1, r2 at centre distance d (arrays broadcast)."""
    r1, r2, d = np.broadcast_arrays(np.asarray(r1, float), np.asarray(r2, float), np.asarray(d, float))
    out = np.zeros(d.shape)
    small = np.minimum(r1, r2)
    inside = d <= np.abs(r1 - r2)
    out[inside] = 4.0 / 3.0 * np.pi * small[inside] ** 3
    part = ~inside & (d < r1 + r2)
    a, b, x = r1[part], r2[part], d[part]
    out[part] = np.pi * (a + b - x) ** 2 * (x * x + 2 * x * b - 3 * b * b + 2 * x * a + 6 * b * a - 3 * a * a) / (12 * x)
    return out


def local_porosity(sim, center=None, diameter: float | None = None) -> float:
    """n_c in a measurement sphere (Eq. 15): 1 − (Σ V_b + Σ V_i − Σ V_c) / V_reg.

    Defaults (Section 2.5): the sphere sits at the box centre with a diameter of 90 % of the shortest
    box side. V_b and V_i are exact (balls inside, lens volumes of balls cut by the region); V_c, the
    overlaps between touching balls (lens volumes, exact), count when their contact point lies inside.
    """
    p, c, w = sim.particles, sim.contacts, sim.walls
    lo, hi = w.box_index()
    pmin = w.point[lo, [0, 1, 2]]
    pmax = w.point[hi, [0, 1, 2]]
    center = 0.5 * (pmin + pmax) if center is None else np.asarray(center, float)
    diameter = 0.9 * float((pmax - pmin).min()) if diameter is None else check_positive("diameter", diameter)
    big = 0.5 * diameter
    d = np.linalg.norm(p.pos - center, axis=1)
    solid = float(lens_volume(p.size, big, d).sum())
    if c.cached:
        return 1.0 - solid / (4.0 / 3.0 * np.pi * big**3)
    on = active_pairs(sim)
    i, j = c.pi[on], c.pj[on]
    dij = np.linalg.norm(p.pos[j] - p.pos[i], axis=1)
    ri, rj = p.radius[i], p.radius[j]
    contact = p.pos[i] + ((ri - 0.5 * (ri + rj - dij)) / dij)[:, None] * (p.pos[j] - p.pos[i])
    inside = np.linalg.norm(contact - center, axis=1) < big
    solid -= float(lens_volume(ri[inside], rj[inside], dij[inside]).sum())
    return 1.0 - solid / (4.0 / 3.0 * np.pi * big**3)


def box_volume(walls: Walls) -> float:
    return float(np.prod(box_extent(walls)))


def wall_stress(walls: Walls) -> np.ndarray:
    """Normal stress on each wall of an axis-aligned box [w] (Pa, compression positive): force / face area."""
    return -np.einsum("ij,ij->i", walls.force, walls.normal) / box_face_areas(walls)


def box_stress(walls: Walls) -> np.ndarray:
    """Principal stresses [σx, σy, σz] of a box: mean of the two opposite walls of each axis, Pa."""
    s = wall_stress(walls)
    return np.array([0.5 * (s[walls.index(f"{a}-")] + s[walls.index(f"{a}+")]) for a in "xyz"])


def love_weber_stress(sim, volume: float, include_walls: bool = True) -> np.ndarray:
    """Average stress tensor [3, 3] (Pa, compression positive) from contact forces.

    σ = (1/V) [Σ_pairs l ⊗ f_j − Σ_wall contacts (x_c − x_p) ⊗ f_p], with l = x_j − x_i the branch
    vector and f_j the force on the second body (Love–Weber). With ``include_walls`` the body–wall
    contacts, whose branch runs from the centre to the contact point, close the sum so that it equals
    the boundary stress in equilibrium. Called after a step, it pairs that step's forces with the
    positions it produced: the branch vectors are off by |v|·dt, negligible in quasi-static runs.
    """
    check_positive("volume", volume)
    p, c = sim.particles, sim.contacts
    l = p.pos[c.pj] - p.pos[c.pi]
    s = l.T @ (-c.f)
    if include_walls and c.wp.shape[0]:
        arm = c.wc - p.pos[c.wp]
        s -= arm.T @ c.wf
    s = 0.5 * (s + s.T)
    return s / volume


def unbalanced_force(sim) -> float:
    """Mean resultant force on the bodies over the mean contact force (0 in static equilibrium)."""
    p, c = sim.particles, sim.contacts
    resid = np.linalg.norm(p.force, axis=1).mean()
    fc = np.concatenate([np.linalg.norm(c.f, axis=1), np.linalg.norm(c.wf, axis=1)])
    fc = fc[fc > 0]
    if fc.size == 0:
        return math.inf if resid > 0 else 0.0
    return float(resid / fc.mean())


def elastic_energy(sim) -> float:
    """Energy stored in the contact springs, J: ½ fn²/Kn + ½ |fs|²/Ks + ½ |M|²/Kr over all contacts."""
    p, c, law = sim.particles, sim.contacts, sim.law
    e = 0.0
    ri, rj = p.size[c.pi], p.size[c.pj]
    kn = law.emod * np.pi * np.minimum(ri, rj) ** 2 / (ri + rj)  # Eq. 3
    rm = ri * rj / (ri + rj)  # Eq. 7
    rows = [(c.f, c.fs, c.mom, kn, rm)]
    if c.wp.shape[0]:
        r = p.size[c.wp]
        rows.append((c.wf, c.wfs, c.wmom, law.emod * np.pi * r, r))
    for f, fs, mom, k, arm in rows:
        ks = k / law.kn_ks
        fn2 = np.maximum((f**2).sum(axis=1) - (fs**2).sum(axis=1), 0.0)
        e += float((0.5 * fn2 / k).sum() + (0.5 * (fs**2).sum(axis=1) / ks).sum()
                   + (0.5 * (mom**2).sum(axis=1) / (ks * arm**2)).sum())
    return e


def kinetic_energy(particles) -> float:
    """Translational plus rotational kinetic energy, J (true masses, not density-scaled; non-spheres:
    ½ ω·L with L from the true inertia)."""
    p = particles
    rot = 0.5 * (p.inertia * p.omega**2).sum() if np.all(p.kind == 0) else \
        0.5 * float(np.einsum("ij,ij->", p.omega, world_angmom(p.quat, p.inertia, p.omega)))
    return float(0.5 * (p.mass * (p.vel**2).sum(axis=1)).sum() + rot)


def inertial_number(strain_rate: float, d50: float, density: float, pressure: float) -> float:
    """I = ε̇ · d50 · sqrt(ρ / p) (quasi-static when I ≤ 1e-4, Section 2.4)."""
    return float(abs(strain_rate) * d50 * math.sqrt(density / pressure)) if pressure > 0 else math.inf
