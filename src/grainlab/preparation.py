"""Sample preparation, method 1 of Section 2.4: isotropic compaction with the compaction friction
tuned so that the porosity at p0 hits a target.

Porosity at p0 grows with the friction during compaction. Bisection over repeated compactions of the
same seeded cloud brackets the friction that gives the target within ``tol``. The test friction is
then restored and the sample re-equilibrated at p0 by the six servo walls.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import measure, packing
from .law import ContactLaw
from .results import SAMPLE_ARRAYS
from .servo import StressServo
from .simulation import Simulation
from .state import spheres
from .validate import check_number
from .walls import box

PAPER_BOX = (0.2, 0.2, 0.3)  # m, Section 2.4


@dataclass
class Preparation:
    """What a preparation did: the friction tried at each compaction and the porosity it gave."""

    target: float
    tries: list = field(default_factory=list)  # (compaction μ, porosity, steps)
    mu_compaction: float = float("nan")
    steps: int = 0


def _compact(radius, seed, law, mu, p0, stress_tol, unbalanced_tol):
    rng = np.random.default_rng(seed)
    parts, lo, hi = packing.lattice_cloud(radius, aspect=(2.0, 2.0, 3.0), rng=rng)
    sim = packing.compact(parts, lo, hi, ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=mu, mu_r=0.0), p0,
                          stress_tol=stress_tol, unbalanced_tol=unbalanced_tol)
    return sim, measure.porosity(sim.particles, measure.box_volume(sim.walls))


def equilibrate(sim: Simulation, p0: float, stress_tol: float = 0.01, unbalanced_tol: float = 0.01,
                max_steps: int = 200_000, check_every: int = 200) -> int:
    """Hold the six walls at p0 until every wall stress is within ``stress_tol`` and the unbalanced-force
    ratio below ``unbalanced_tol``; the walls are left at rest. Returns the steps taken."""
    w = sim.walls
    servo = StressServo(w, {name: p0 for name in w.names}, vmax=1e-3 * float(sim.particles.radius.mean()) / sim.dt)
    start = sim.step_count
    while sim.step_count - start < max_steps:
        for _ in range(check_every):
            servo.update(sim.dt)
            sim.step()
        if np.all(np.abs(servo.error()) < stress_tol) and measure.unbalanced_force(sim) < unbalanced_tol:
            w.vel[:] = 0.0
            return sim.step_count - start
    w.vel[:] = 0.0
    raise RuntimeError(f"equilibrium at p0 = {p0:g} Pa not reached in {max_steps} steps: wall stresses "
                       f"{measure.box_stress(w).round(0).tolist()} Pa, unbalanced force {measure.unbalanced_force(sim):.3g}")


def prepare_isotropic(radius: np.ndarray, porosity: float, p0: float, law: ContactLaw, seed: int = 0,
                      tol: float = 0.002, mu_max: float = 1.0, max_tries: int = 12, stress_tol: float = 0.01,
                      unbalanced_tol: float = 0.01) -> tuple[Simulation, Preparation]:
    """Isotropic compaction to ``p0`` (Pa) with the compaction friction tuned so that the porosity is
    ``porosity`` ± ``tol``; the returned sample has ``law`` restored and is in equilibrium at p0."""
    porosity = check_number("porosity", porosity, 0.0, 1.0, lo_open=True, hi_open=True)
    p0 = check_number("p0", p0, 0.0, None, lo_open=True)
    tol = check_number("tol", tol, 0.0, None, lo_open=True)
    prep = Preparation(porosity)

    def attempt(mu):
        sim, n = _compact(radius, seed, law, mu, p0, stress_tol, unbalanced_tol)
        prep.tries.append((mu, n, sim.step_count))
        prep.steps += sim.step_count
        return sim, n

    lo_mu, hi_mu = 0.0, mu_max
    sim, n_lo = attempt(lo_mu)
    best = (abs(n_lo - porosity), lo_mu, sim)
    if n_lo > porosity + tol:
        raise ValueError(f"porosity = {porosity:g}: too dense for these spheres at p0 = {p0:g} Pa; frictionless "
                         f"compaction gives {n_lo:.4f}, allowed range [{n_lo - tol:.4f}, ...]")
    if abs(n_lo - porosity) > tol:
        sim, n_hi = attempt(hi_mu)
        if n_hi < porosity - tol:
            raise ValueError(f"porosity = {porosity:g}: too loose for these spheres at p0 = {p0:g} Pa; compaction "
                             f"friction {mu_max:g} gives {n_hi:.4f}, allowed range [{n_lo:.4f}, {n_hi:.4f}]")
        best = min(best, (abs(n_hi - porosity), hi_mu, sim), key=lambda b: b[0])
        while best[0] > tol and len(prep.tries) < max_tries:
            mid = 0.5 * (lo_mu + hi_mu)
            sim, n = attempt(mid)
            if n < porosity:
                lo_mu = mid
            else:
                hi_mu = mid
            best = min(best, (abs(n - porosity), mid, sim), key=lambda b: b[0])
        if best[0] > tol:
            raise RuntimeError(f"porosity {porosity:g} ± {tol:g} not reached in {max_tries} compactions: "
                               f"tries (μ, n) = {[(round(a, 4), round(b, 4)) for a, b, _ in prep.tries]}")
    _, prep.mu_compaction, sim = best
    sim.law = law
    prep.steps += equilibrate(sim, p0, stress_tol, unbalanced_tol)
    return sim, prep


def sample_arrays(sim: Simulation) -> dict:
    """The arrays a sample file stores (:data:`grainlab.results.SAMPLE_ARRAYS`)."""
    p, w = sim.particles, sim.walls
    density = p.mass / p.volume()
    return dict(zip(SAMPLE_ARRAYS, (p.pos, p.radius, density, w.point, w.normal)))


def sample_simulation(arrays: dict, law: ContactLaw, wall_mu: float = 0.0, **options) -> Simulation:
    """A simulation of a stored sample between its six box walls (x-, x+, y-, y+, z-, z+)."""
    point, normal = arrays["wall_point"], arrays["wall_normal"]
    lo = np.array([point[2 * k, k] for k in range(3)])
    hi = np.array([point[2 * k + 1, k] for k in range(3)])
    expected = box(lo, hi).normal
    if point.shape != (6, 3) or not np.allclose(normal, expected):
        raise ValueError("sample: the walls are not the six axis-aligned box walls grainlab writes")
    parts = spheres(arrays["pos"], arrays["radius"], density=arrays["density"])
    return Simulation(parts, box(lo, hi, mu=wall_mu, mu_r=0.0), law, **options)


def scale_to_box(sim: Simulation, target=PAPER_BOX) -> float:
    """Scale the whole sample (positions, radii, walls) so that its box volume equals that of ``target``.

    With Eq. 3 (Kn ∝ Emod·r) a uniform scaling leaves stresses and strains unchanged, which is why
    the paper calls the size scaling mechanically transparent. Returns the factor."""
    p, w, c = sim.particles, sim.walls, sim.contacts
    s = float((np.prod(target) / measure.box_volume(w)) ** (1.0 / 3.0))
    p.pos *= s
    p.vel *= s
    p.radius *= s
    p.mass *= s**3
    p.inertia *= s**5
    w.point *= s
    for forces in (c.fs, c.wfs):  # Kn ∝ r and δ ∝ r: forces ∝ s², moments ∝ s³
        forces *= s**2
    for moments in (c.mom, c.wmom):
        moments *= s**3
    sim.skin *= s
    sim.rebuild()
    return s
