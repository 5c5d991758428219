"""Sample preparation (Section 2.4), with the preparation friction tuned so that the porosity at p0
hits a target. Method 1: isotropic compaction of a contact-free cloud. Method 2: deposition of a random cloud under
enhanced gravity, top wall brought onto the grains, isotropic compression to p0.

Porosity at p0 grows with the friction during compaction. Repeated compactions of the same seeded
cloud bracket the friction that gives the target and narrow the bracket (regula falsi pulled towards
bisection, robust to the scatter of n(μ)) until the porosity is within ``tol``. The test friction is
then restored and the sample re-equilibrated at p0 by the six servo walls; a loose packing may settle
there, and if it then misses the target the same search runs on the settled porosity.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from grainlab.engine import measure
from grainlab.lab import packing
from grainlab.engine.law import ContactLaw
from grainlab.io.results import SAMPLE_ARRAYS
from grainlab.engine.simulation import Simulation
from grainlab.engine.state import polyhedra, spheres
from grainlab.validate import check_number
from grainlab.engine.walls import box

PAPER_BOX = (0.2, 0.2, 0.3)  # m, Section 2.4
# the range of a target porosity (check_number's bounds), the one rule of it: the experiments' schema takes it too
POROSITY = {"lo": 0.0, "hi": 1.0, "lo_open": True, "hi_open": True}


@dataclass
class Preparation:
    """What a preparation did: the friction tried at each compaction and the porosity it gave."""

    target: float
    tries: list = field(default_factory=list)  # (compaction μ, μr, porosity, steps)
    settled: list = field(default_factory=list)  # (compaction μ, μr, porosity with the test's friction, steps)
    mu_compaction: float = float("nan")
    mu_r_compaction: float = 0.0
    steps: int = 0


SAMPLE_ASPECT = (2.0, 2.0, 3.0)  # the compaction box: 1.5 times as tall as wide (growth keeps it)
CLOUD_FRACTION = 0.25  # solid fraction of the deposition cloud's bounding spheres
CLOUD_SLENDERNESS = 3.0  # a cloud of spheres 3 times as tall as wide settles about 1.5 times as tall as wide


def _compact(radius, seed, law, mu, mu_r, p0, stress_tol, unbalanced_tol, by):
    """Method 1 for one pair of frictions: growth (or walls moving in) and six-wall servo to p0."""
    rng = np.random.default_rng(seed)
    parts, lo, hi = packing.lattice_cloud(radius, aspect=SAMPLE_ASPECT, rng=rng)
    return packing.compact(parts, lo, hi, ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=mu, mu_r=mu_r), p0,
                           stress_tol=stress_tol, unbalanced_tol=unbalanced_tol, by=by,
                           shapes=packing.table_of(radius))


def _frictions(t: float, mu_max: float, mu_r_max: float) -> tuple[float, float]:
    """The preparation frictions for the tuning knob t in [0, 2]: μ rises first, then μr."""
    return mu_max * min(t, 1.0), mu_r_max * max(t - 1.0, 0.0)


POROSITY_MEASURES = {  # which porosity a preparation targets (issue 9 compares both readings of Section 2.4)
    "global": lambda sim: measure.porosity(sim.particles, measure.box_volume(sim.walls)),  # n_b, Eq. 14
    "local": measure.local_porosity,  # n_c, Eq. 15: the central measurement sphere, free of the wall layers
}


def noise_fall(n_of_t: dict) -> float:
    """The largest fall of the porosity between two tries as the friction knob t grows (0 where n(t) is
    non-decreasing): the sampling noise of the measure, which no tolerance below it can beat."""
    fall, top = 0.0, -np.inf
    for t in sorted(n_of_t):
        top = max(top, n_of_t[t])
        fall = max(fall, top - n_of_t[t])
    return fall


def _not_reached(porosity, tol, max_tries, tries, n_of_t, when="") -> RuntimeError:
    """The error of a tuning that ran out of tries, with the noise of n(μ) when that is the reason."""
    fall = noise_fall(n_of_t)
    why = (f"; n is not monotonic in the friction at this size: it falls by up to {fall:.4f} as the friction "
           f"grows, more than the tolerance: use more grains or a tolerance of at least {fall:.3f}"
           if fall > tol else "")
    return RuntimeError(f"porosity {porosity:g} ± {tol:g} not reached{when} in {max_tries} tries: "
                        f"(μ, μr, n) = {[(round(a, 4), round(b, 4), round(c, 4)) for a, b, c, _ in tries]}{why}")


def _interpolated(lo, hi, n_lo, n_hi, porosity, in_log, pulled):
    """The next try inside the bracket [lo, hi] of the knob: regula falsi (in ln t with ``in_log``), pulled
    halfway to the midpoint so that noise in n(μ) cannot stall it (always, unless in ln t and not ``pulled``)."""
    frac = (porosity - n_lo) / (n_hi - n_lo) if n_hi != n_lo else 0.5
    frac = min(max(frac, 0.0), 1.0)
    if in_log:
        return lo * (hi / lo) ** (0.5 * (frac + 0.5) if pulled else frac)
    return lo + (hi - lo) * 0.5 * (frac + 0.5)


@dataclass
class _Try:
    """One compaction of a tuning: its state (None where replayed without it), porosity and steps; the
    porosity it settles to with the test's friction (None until measured); the store's (n, steps) of that."""

    sim: object
    n: float
    steps: int
    settled: float | None = None
    replayed: tuple | None = None


class _Tries:
    """The tries of one tuning, by knob t: the compaction (replayed from ``store`` where a previous attempt
    finished it; remade from its seed where only its porosity was kept) and its porosity; and the porosity
    it settles to once the test's ``law`` is restored and the sample re-equilibrated at p0 (``restore``:
    p0, stress_tol, unbalanced_tol)."""

    def __init__(self, make, porosity_of, prep, store, mu_max, mu_r_max, law, restore):
        self.make, self.porosity_of, self.prep, self.store = make, porosity_of, prep, store
        self.mu_max, self.mu_r_max, self.law, self.restore = mu_max, mu_r_max, law, restore
        self.known: dict[float, _Try] = {}
        self.kept = None  # (t, restored sim) of the best try settled so far
        self.on_settled = False  # phase 2: the best try is the one whose settled porosity is closest

    def frictions(self, t):
        return _frictions(t, self.mu_max, self.mu_r_max)

    def best(self) -> float:
        target = self.prep.target
        if self.on_settled:
            return min((t for t in self.known if self.known[t].settled is not None),
                       key=lambda t: abs(self.known[t].settled - target))
        return min(self.known, key=lambda t: abs(self.known[t].n - target))

    def _put(self, t, settled=None):
        if self.store is not None:
            entry = self.known[t]
            self.store.put(t, entry.sim, entry.n, entry.steps, best=self.best(), settled=settled)

    def compacted(self, t) -> float:
        if t not in self.known:
            done = self.store.get(t) if self.store is not None else None
            if done is not None:
                sim, n, steps, replayed = done
            else:
                sim = self.make(*self.frictions(t))
                n, steps, replayed = self.porosity_of(sim), sim.step_count, None
            self.prep.tries.append((*self.frictions(t), n, steps))
            self.prep.steps += steps
            self.known[t] = _Try(sim, n, steps, replayed=replayed)
            if done is None:
                self._put(t)
        return self.known[t].n

    def restored(self, t) -> tuple[Simulation, int]:
        """The compaction at ``t`` with the test's law, re-equilibrated at p0, and the steps that took."""
        entry = self.known[t]
        if self.kept is not None and self.kept[0] == t:
            return self.kept[1], 0
        if entry.sim is None:
            entry.sim = self.make(*self.frictions(t))  # seeded: the same state
        sim = copy.deepcopy(entry.sim)  # the compaction stays as it was (the store may keep it)
        sim.law = self.law
        return sim, packing.equilibrate(sim, *self.restore)

    def settled(self, t) -> float:
        self.compacted(t)
        entry = self.known[t]
        if entry.settled is None:
            if entry.replayed is not None:
                n, steps = entry.replayed
            else:
                sim, steps = self.restored(t)
                n = self.porosity_of(sim)
            entry.settled = n
            self.prep.settled.append((*self.frictions(t), n, steps))
            self.prep.steps += steps
            if entry.replayed is None:
                if self.best() == t or not self.on_settled:
                    self.kept = (t, sim)
                self._put(t, settled=(n, steps))
        return entry.settled


def _narrow(n_at, porosity, lo, hi, done, more, in_log=False, pulled=True) -> None:
    """Narrow the bracket [lo, hi] of the knob around ``porosity`` (n_at(lo) < porosity < n_at(hi)) until
    ``done()`` or not ``more()``."""
    while not done() and more():
        mid = _interpolated(lo, hi, n_at(lo), n_at(hi), porosity, in_log and lo > 0.0, pulled)
        pulled = True
        if n_at(mid) < porosity:
            lo = mid
        else:
            hi = mid


def _compaction_knob(tries, porosity, p0, tol, top, max_tries, what, long_tries) -> float:
    """Phase 1: the knob whose compaction porosity is ``porosity`` ± ``tol``."""
    n_at, known, prep = tries.compacted, tries.known, tries.prep

    def done():
        return min(abs(v.n - porosity) for v in known.values()) <= tol

    # bracket the target, starting from a typical friction; μ = 0 and μ = mu_max are only tried when
    # needed (the frictionless packing is the slowest to settle)
    start = 0.1 / tries.mu_max if tries.mu_max > 0.1 else 1.0
    if n_at(start) > porosity:
        lo_mu, hi_mu = 0.0, start
        if n_at(0.0) > porosity + tol:
            raise ValueError(f"porosity = {porosity:g}: too dense for these spheres at p0 = {p0:g} Pa; frictionless "
                             f"{what} gives {known[0.0].n:.4f}, allowed range [{known[0.0].n - tol:.4f}, ...]")
    else:
        # too dense at the start: with ``long_tries``, twice the friction next, a narrow bracket when the
        # target is near (the deposition's common case); the top (most friction, the loosest packing) only
        # when that is too dense
        lo_mu, hi_mu = start, top
        if long_tries and not done() and 2.0 * start < top:
            if n_at(2.0 * start) >= porosity:
                hi_mu = 2.0 * start
            else:
                lo_mu = 2.0 * start
        if not done() and n_at(hi_mu) < porosity - tol:
            raise ValueError(f"porosity = {porosity:g}: too loose for these spheres at p0 = {p0:g} Pa; {what} "
                             f"with friction {tries.mu_max:g} and rolling friction {tries.mu_r_max:g} gives "
                             f"{known[top].n:.4f}, allowed range [..., {known[top].n + tol:.4f}]")
    _narrow(n_at, porosity, lo_mu, hi_mu, done, lambda: len(prep.tries) < max_tries,
            in_log=long_tries, pulled=not long_tries)
    if not done():
        raise _not_reached(porosity, tol, max_tries, prep.tries, {t: v.n for t, v in known.items()})
    return min(known, key=lambda t: abs(known[t].n - porosity))


def _settled_knob(tries, porosity, p0, tol, first, top, max_tries, what, long_tries) -> float:
    """Phase 2: the knob whose compaction settles, with the test's friction, to ``porosity`` ± ``tol``,
    bracketed from phase 1's knob ``first`` (which misses) and the next compaction tried on the side of the
    target, or the end of the knob (t = ``top`` or 0)."""
    n_at, known, prep, law = tries.settled, tries.known, tries.prep, tries.law
    tries.on_settled = True

    def done():
        return min(abs(v.settled - porosity) for v in known.values() if v.settled is not None) <= tol

    looser = n_at(first) < porosity  # the sample settled denser than asked: more friction
    ends = sorted(t for t in known if t > first) + [top] if looser else \
        sorted((t for t in known if t < first), reverse=True) + [0.0]
    for end in ends:
        if done() or (n_at(end) >= porosity) == looser:
            break
    n_end = n_at(end)
    with_law = f"with their test friction (mu {law.mu:g}, mu_r {law.mu_r:g}) at p0 = {p0:g} Pa"
    if looser and n_end < porosity - tol:
        raise ValueError(f"porosity = {porosity:g}: too loose for these spheres {with_law}; {what} with friction "
                         f"{tries.mu_max:g} and rolling friction {tries.mu_r_max:g} gives {known[top].n:.4f} "
                         f"and settles to {n_end:.4f} (e0 {n_end / (1.0 - n_end):.3f}) once the test's friction is "
                         f"restored, allowed range [..., {n_end + tol:.4f}]")
    if not looser and n_end > porosity + tol:
        raise ValueError(f"porosity = {porosity:g}: too dense for these spheres {with_law}; frictionless {what} "
                         f"settles to {n_end:.4f}, allowed range [{n_end - tol:.4f}, ...]")
    lo, hi = sorted((first, end))
    _narrow(n_at, porosity, lo, hi, done, lambda: len(prep.settled) < max_tries, in_log=long_tries)
    if not done():
        raise _not_reached(porosity, tol, max_tries, prep.settled,
                           {t: v.settled for t, v in known.items() if v.settled is not None},
                           " once the test's friction is restored")
    return tries.best()


def _tune(make, porosity: float, p0: float, law: ContactLaw, tol: float, mu_max: float, mu_r_max: float,
          max_tries: int, stress_tol: float, unbalanced_tol: float, what: str,
          store=None, target_measure: str = "global", long_tries: bool = False) -> tuple[Simulation, Preparation]:
    """Tune the preparation frictions of ``make(mu, mu_r) -> sim`` until the porosity at p0 with the test's
    ``law`` restored is within ``tol`` (Section 2.4: the friction is tuned "to reach the same initial
    porosity" as the test). One knob t in [0, 2] raises the friction μ up to ``mu_max``, then the rolling
    friction μr up to ``mu_r_max`` (Section 2.4 tunes both), so that porosity grows with t.
    Phase 1 tunes t on the compaction's porosity. A loose packing made with much friction settles once the
    test's lower friction is restored; if it then misses the target, phase 2 tunes t on the settled
    porosity, between phase 1's knob and the top, and refuses a target looser than the top settles to.
    ``target_measure`` names the porosity that must hit the target (:data:`POROSITY_MEASURES`). ``store`` (a
    :class:`grainlab.experiments.checkpoint.TuningStore`) replays the compactions a previous attempt finished.
    ``long_tries`` (the deposition, whose tries are long): when the first try is too dense, try twice its
    friction before the largest (it saves the try at the largest friction when the target is near), and
    interpolate in ln t, where the settled porosity is closer to linear, the first time without the pull
    to the midpoint (docs/polyhedra.md, "Initial fabric (Table 5)")."""
    porosity = check_number("porosity", porosity, **POROSITY)
    if target_measure not in POROSITY_MEASURES:
        raise ValueError(f"porosity_measure = {target_measure!r}: must be one of {', '.join(POROSITY_MEASURES)}")
    p0 = check_number("p0", p0, 0.0, None, lo_open=True)
    tol = check_number("tol", tol, 0.0, None, lo_open=True)
    prep = Preparation(porosity)
    tries = _Tries(make, POROSITY_MEASURES[target_measure], prep, store, mu_max, mu_r_max, law,
                   (p0, stress_tol, unbalanced_tol))
    top = 2.0 if mu_r_max > 0.0 else 1.0
    best = _compaction_knob(tries, porosity, p0, tol, top, max_tries, what, long_tries)
    if abs(tries.settled(best) - porosity) > tol:
        best = _settled_knob(tries, porosity, p0, tol, best, top, max_tries, what, long_tries)
    prep.mu_compaction, prep.mu_r_compaction = _frictions(best, mu_max, mu_r_max)
    return tries.restored(best)[0], prep


def prepare_isotropic(radius: np.ndarray, porosity: float, p0: float, law: ContactLaw, seed: int = 0,
                      tol: float = 0.002, mu_max: float = 1.0, mu_r_max: float = 0.5, max_tries: int = 12,
                      stress_tol: float = 0.01, unbalanced_tol: float = 0.01,
                      store=None, target_measure: str = "global",
                      compaction: str = "growth") -> tuple[Simulation, Preparation]:
    """Method 1: isotropic compaction of a cloud to ``p0`` (Pa) (``compaction``: radius growth or walls
    moving in, :func:`grainlab.lab.packing.compact`) with the compaction friction tuned so that the porosity
    (``target_measure``: global n_b or local n_c) is ``porosity`` ± ``tol``; the sample returned has
    ``law`` restored, in equilibrium at p0.
    ``store``: see :func:`_tune`."""
    def make(mu, mu_r):
        return _compact(radius, seed, law, mu, mu_r, p0, stress_tol, unbalanced_tol, compaction)

    return _tune(make, porosity, p0, law, tol, mu_max, mu_r_max, max_tries, stress_tol, unbalanced_tol,
                 "compaction", store, target_measure)


DEPOSITION_WEIGHT = 0.1  # the settled column's weight over p0 that the enhanced gravity is scaled on


def _deposition_cloud(radius, seed):
    """The random cloud of a deposition and the height the enhanced gravity is scaled on. Its width is that of
    a cloud of spheres of the grains' own volume, :data:`CLOUD_SLENDERNESS` times as tall as wide at
    :data:`CLOUD_FRACTION`, and its height holds the grains' bounding spheres at that fraction, so that any
    shape settles into a column about as slender as the spheres' (and the compaction box). For spheres this is
    the cloud of grainlab 0.5; elongated grains fill a third of their bounding spheres, and in that box their
    column settled at 0.27 of its width (a slab, not a triaxial sample)."""
    vs = float((packing.volume_radii(radius) ** 3).sum())
    vb = float((packing.bounding_radii(radius) ** 3).sum())
    tall = CLOUD_SLENDERNESS * vb / vs  # the cloud's height over its width (exactly CLOUD_SLENDERNESS for spheres)
    parts, lo, hi = packing.random_cloud(radius, aspect=(2.0, 2.0, 2.0 * tall), solid_fraction=CLOUD_FRACTION,
                                         seed=seed)
    # about the height of the settled column (for spheres; as slender for other shapes)
    return parts, lo, hi, 0.3 * float(hi[2] - lo[2]) * (CLOUD_SLENDERNESS / tall)


def _deposit(radius, seed, law, mu, mu_r, p0, stress_tol, unbalanced_tol, weight_ratio=DEPOSITION_WEIGHT,
             max_falls=10.0):
    """Method 2 for one pair of frictions: settle a random cloud under enhanced gravity, bring the top wall down
    onto it, switch gravity off and compress isotropically to p0 with the six walls. The settling may take
    ``max_falls`` times the steps of a fall through the cloud's height (local damping α leaves (1 − α)·g
    to a falling grain; the settling took 3.5 falls in the tests of docs/polyhedra.md)."""
    parts, lo, hi, height = _deposition_cloud(radius, seed)
    walls = box(lo, hi, mu=0.0, mu_r=0.0)
    density = float(parts.mass[0] / parts.volume()[0])
    g = weight_ratio * p0 / (density * height)  # enhanced gravity: the column weighs `weight_ratio` × p0
    sim = Simulation(parts, walls, ContactLaw(emod=law.emod, kn_ks=law.kn_ks, mu=mu, mu_r=mu_r),
                     gravity=(0.0, 0.0, -g), shapes=packing.table_of(radius))
    settle_speed = 1e-2 * np.sqrt(g * 2.0 * float(parts.size.mean()))
    fall = np.sqrt(2.0 * float(hi[2] - lo[2]) / ((1.0 - sim.damping) * g)) / sim.next_dt
    max_steps = max(500_000, int(max_falls * fall))
    while sim.step_count < max_steps:
        sim.run(500)
        if np.sqrt((parts.vel**2).sum(axis=1)).mean() < settle_speed:
            break
    else:
        raise RuntimeError(f"deposition did not settle in {max_steps} steps ({max_falls:g} falls through the cloud): "
                           f"mean speed {np.sqrt((parts.vel**2).sum(axis=1)).mean():.3g} m/s, settled below "
                           f"{settle_speed:.3g} m/s")
    top = walls.index("z+")
    walls.point[top, 2] = float((parts.pos[:, 2] + parts.radius).max())  # top wall onto the grains
    sim.gravity = np.zeros(3)
    sim.rebuild()
    packing.equilibrate(sim, p0, stress_tol, unbalanced_tol)
    return sim


def prepare_deposition(radius: np.ndarray, porosity: float, p0: float, law: ContactLaw, seed: int = 0,
                       tol: float = 0.002, mu_max: float = 1.0, mu_r_max: float = 0.5, max_tries: int = 12,
                       stress_tol: float = 0.01, unbalanced_tol: float = 0.01,
                       store=None, target_measure: str = "global",
                       weight_ratio: float = DEPOSITION_WEIGHT) -> tuple[Simulation, Preparation]:
    """Method 2: deposition under enhanced gravity (the settled column weighs ``weight_ratio`` × p0), top
    wall, isotropic compression to p0, with the deposition friction tuned to the target porosity; ``law``
    restored, in equilibrium at p0. ``store``: see :func:`_tune`."""
    weight_ratio = check_number("deposition_weight", weight_ratio, 0.0, 100.0, lo_open=True)

    def make(mu, mu_r):
        return _deposit(radius, seed, law, mu, mu_r, p0, stress_tol, unbalanced_tol, weight_ratio)

    return _tune(make, porosity, p0, law, tol, mu_max, mu_r_max, max_tries, stress_tol, unbalanced_tol,
                 "deposition", store, target_measure, long_tries=True)


def sample_arrays(sim: Simulation) -> dict:
    """The arrays a sample file stores (:data:`grainlab.io.results.SAMPLE_ARRAYS`)."""
    p, w = sim.particles, sim.walls
    density = p.mass / p.volume()
    arrays = dict(zip(SAMPLE_ARRAYS, (p.pos, p.radius, density, w.point, w.normal)))
    if sim.rigid:
        s = sim.shapes
        density = p.mass / (p.size**3 * s.volume[p.shape])
        arrays.update(density=density, quat=p.quat, size=p.size, shape=p.shape, shape_verts=s.verts,
                      shape_vstart=s.vstart, shape_tris=s.tris, shape_tstart=s.tstart, shape_rounding=s.rounding,
                      shape_names=np.array(s.names or [f"shape-{k}" for k in range(s.n)]))
    return arrays


def sample_shapes(arrays: dict):
    """The shape table of a stored polyhedral sample, or None. The stored templates are used as they are
    (vertices to the bit); their mass properties are recomputed from them (grainlab.shapes.polyhedron)."""
    if "shape_verts" not in arrays:
        return None
    from grainlab.shapes.polyhedron import mass_properties
    from grainlab.shapes.table import ShapeTable, Template

    vs, ts, rr = arrays["shape_vstart"], arrays["shape_tstart"], arrays["shape_rounding"]
    names = [str(s) for s in arrays["shape_names"]] if "shape_names" in arrays else \
        [f"shape-{k}" for k in range(rr.shape[0])]
    templates = []
    for k in range(rr.shape[0]):
        v = arrays["shape_verts"][vs[k]:vs[k + 1]]
        t = arrays["shape_tris"][ts[k]:ts[k + 1]] - vs[k]
        mp = mass_properties(v, t, float(rr[k]))
        templates.append(Template(names[k], v, t, float(rr[k]), mp["volume"], np.diag(mp["inertia"]).copy()))
    return ShapeTable.of(templates)


def sample_box(arrays: dict) -> tuple[np.ndarray, np.ndarray]:
    """Corners (lo, hi) of the box of a stored sample, whose walls are x-, x+, y-, y+, z-, z+."""
    point, normal = arrays["wall_point"], arrays["wall_normal"]
    if point.shape != (6, 3):
        raise ValueError("sample: the walls are not the six axis-aligned box walls grainlab writes")
    lo, hi = point[[0, 2, 4], [0, 1, 2]], point[[1, 3, 5], [0, 1, 2]]
    if not np.allclose(normal, box(lo, hi).normal):
        raise ValueError("sample: the walls are not the six axis-aligned box walls grainlab writes")
    return lo, hi


def sample_simulation(arrays: dict, law: ContactLaw, wall_mu: float = 0.0, **options) -> Simulation:
    """A simulation of a stored sample between its six box walls (x-, x+, y-, y+, z-, z+)."""
    lo, hi = sample_box(arrays)
    table = sample_shapes(arrays)
    if table is None:
        parts = spheres(arrays["pos"], arrays["radius"], density=arrays["density"])
    else:
        parts = polyhedra(arrays["pos"], arrays["size"], arrays["shape"], table, density=arrays["density"],
                          quat=arrays["quat"])
    return Simulation(parts, box(lo, hi, mu=wall_mu, mu_r=0.0), law, shapes=table, **options)


def scale_to_box(sim: Simulation, target=PAPER_BOX) -> float:
    """Scale the whole sample (positions, radii, walls) so that its box volume equals that of ``target``.

    With Eq. 3 (Kn ∝ Emod·r) a uniform scaling leaves stresses and strains unchanged, which is why
    the paper calls the size scaling mechanically transparent: masses scale as s³ and stiffnesses as s,
    so times (sqrt(m/k), the time step) scale as s, velocities are unchanged and angular velocities
    scale as 1/s. The scaled sample then follows the same motion in scaled lengths and times. Returns
    the factor."""
    p, w, c = sim.particles, sim.walls, sim.contacts
    s = float((np.prod(target) / measure.box_volume(w)) ** (1.0 / 3.0))
    for lengths in (p.pos, p.radius, p.size, c.c, c.wc, w.point, sim._ref_pos, c.gap, c.ov, c.wov):
        lengths *= s
    p.omega /= s  # lengths × s over times × s: velocities keep their values
    p.angmom *= s**4  # I ω: s⁵ / s
    p.mass *= s**3
    p.inertia *= s**5
    for forces in (c.fs, c.wfs, c.f, c.wf, p.force, w.force):  # Kn ∝ r and δ ∝ r: forces ∝ s²
        forces *= s**2
    for moments in (c.mom, c.wmom, c.tj, p.torque):
        moments *= s**3
    w.stiffness *= s
    c.wkn *= s
    sim.skin *= s
    if sim.adaptive_timestep:
        sim._dt *= s  # the last step's, in the scaled times (the loop renews it)
    sim._update_timestep()  # the neighbour lists stay exact: every length, the skin included, scaled by s
    return s
