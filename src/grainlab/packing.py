"""Packings: contact-free clouds and their isotropic compaction between six walls.

The sample preparation procedures of Section 2.4 (friction tuning to a target porosity, gravity
deposition) build on these pieces.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from .law import ContactLaw
from .measure import box_stress, unbalanced_force
from .servo import StressServo
from .simulation import Simulation
from .state import Particles, spatial_order, spheres
from .validate import check_number
from .walls import box


def uniform_radii(n: int, r_min: float, size_ratio: float, rng: np.random.Generator) -> np.ndarray:
    """Radii uniform in [r_min, size_ratio · r_min]."""
    check_number("size_ratio", size_ratio, 1.0, None)
    return rng.uniform(r_min, size_ratio * r_min, n)


def lattice_cloud(radius: np.ndarray, aspect=(2.0, 2.0, 3.0), rng: np.random.Generator | None = None,
                  density: float = 2650.0) -> tuple[Particles, np.ndarray, np.ndarray]:
    """Spheres without contact on a jittered cubic lattice filling a box of the given aspect ratio.

    Returns the particles (in Z-order, for memory locality) and the box corners lo, hi (m).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    n = radius.shape[0]
    a = np.asarray(aspect, dtype=float)
    spacing = 2.0 * radius.max() * 1.02
    scale = (n / np.prod(a)) ** (1.0 / 3.0)
    dims = np.maximum(np.ceil(a * scale).astype(int), 1)
    while np.prod(dims) < n:
        dims[np.argmin(dims / a)] += 1
    ijk = np.stack(np.unravel_index(np.arange(np.prod(dims)), dims), axis=1)[:n]
    jitter = 0.5 * (spacing - 2.0 * radius.max()) * rng.uniform(-1.0, 1.0, (n, 3))
    pos = (ijk + 0.5) * spacing + jitter
    lo = np.zeros(3)
    hi = dims * spacing
    rad = rng.permutation(radius)
    order = spatial_order(pos, spacing)
    return spheres(pos[order], rad[order], density=density), lo, hi


def compact(particles: Particles, lo, hi, law: ContactLaw, p0: float, wall_mu: float = 0.0,
            stress_tol: float = 0.01, unbalanced_tol: float = 0.01, max_steps: int = 200_000,
            damping: float = 0.7, check_every: int = 100, growth_per_check: float = 5e-3,
            progress: bool | None = False) -> Simulation:
    """Isotropic compaction to the mean pressure ``p0`` (Pa) between six walls.

    Two stages: the radii grow in place (one size factor for all, so the size distribution keeps its
    shape; density constant) by ``growth_per_check`` per ``check_every`` steps until the mean wall
    stress reaches ``p0``, so that bodies rearrange locally instead of being swept across the box;
    then the six walls are servo-controlled to ``p0``. Stops when every wall stress is within
    ``stress_tol`` of p0 and the unbalanced-force ratio is below ``unbalanced_tol``; raises
    ``RuntimeError`` after ``max_steps``. ``progress``: a bar on stderr (None: only on a terminal)
    showing the worst wall-stress error, the unbalanced force and the porosity.
    """
    p0 = check_number("p0", p0, 0.0, None, lo_open=True)
    walls = box(lo, hi, mu=wall_mu, mu_r=0.0)
    sim = Simulation(particles, walls, law, damping=damping)
    servo = StressServo(walls, {name: p0 for name in walls.names}, vmax=1e-3 * float(particles.radius.mean()) / sim.dt)
    growing = True
    bar = tqdm(total=100, desc="compaction", unit="%", disable=None if progress is None else not progress,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining} {postfix}")
    for _ in range(0, max_steps, check_every):
        if growing:
            stress = float(box_stress(walls).mean())
            growing = stress < p0
            if growing:  # slow down near p0: a jammed packing turns growth straight into overlap
                _scale_radii(particles, 1.0 + growth_per_check * max(0.02, 1.0 - stress / p0))
                sim.rebuild()
        for _ in range(check_every):
            if not growing:
                servo.update(sim.dt)
            sim.step()
        err = float(np.abs(servo.error()).max())
        ub = unbalanced_force(sim)
        # progress: stress build-up to p0 (growth), then convergence of both criteria (servo)
        done = 50.0 * min(1.0, 1.0 - err) if growing else 50.0 + 50.0 * min(1.0, stress_tol / max(err, 1e-12), unbalanced_tol / max(ub, 1e-12))
        bar.update(max(0.0, done - bar.n))
        bar.set_postfix_str(f"stress error {err:.3f}, unbalanced {ub:.3g}, steps {sim.step_count}")
        if not growing and err < stress_tol and ub < unbalanced_tol:
            walls.vel[:] = 0.0
            bar.close()
            return sim
    bar.close()
    raise RuntimeError(f"compaction to p0 = {p0:g} Pa did not converge in {max_steps} steps: wall stresses "
                       f"{box_stress(walls).round(0).tolist()} Pa, unbalanced force {unbalanced_force(sim):.3g}")


def _scale_radii(p: Particles, s: float) -> None:
    p.radius *= s
    p.mass *= s**3
    p.inertia *= s**5
