"""Triaxial loading paths on a six-wall box sample (Section 2.4; axis z is axial).

- drained: axial strain rate imposed by the z walls, lateral (x, y) walls servo-controlled at σ3;
- undrained (constant volume): axial strain rate imposed, lateral walls moved so that the box volume
  stays constant; the excess pore pressure is Δu = σ3,0 − σ'3.

Compression shortens the sample (axial strain > 0), extension lengthens it (axial strain < 0).
The strain rate follows from a target inertial number, I = ε̇ · d50 · sqrt(ρ / p0) (default 1e-4).
Conventions: stresses compression-positive; volumetric strain > 0 in contraction; q = σ_axial − σ_radial
(negative in extension); sigma1 ≥ sigma2 ≥ sigma3 are the principal wall stresses. The state a
geotechnical engineer reads: stress ratio η = q/p (signed like q), mobilised friction angle
φ' = asin((σ1 − σ3)/(σ1 + σ3)) (≥ 0 in compression and extension) and dilatancy d = −Δεv/|Δεq|
between two rows, εq = εa − εv/3 the triaxial shear strain (d > 0 while the sample dilates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grainlab.engine import measure, timeloop
from grainlab.engine.servo import StressServo
from grainlab.engine.simulation import Simulation, SimulationError
from grainlab.validate import check_number

PATHS = ("drained-compression", "drained-extension", "undrained-compression", "undrained-extension")
COLUMNS = ("axial_strain", "volumetric_strain", "q_kPa", "p_kPa", "sigma1_kPa", "sigma2_kPa", "sigma3_kPa",
           "void_ratio", "porosity", "coordination", "mechanical_coordination", "fabric_A", "inertial_number",
           "unbalanced_force", "excess_pore_pressure_kPa", "stress_ratio", "friction_angle_deg", "dilatancy")
LATERAL = ("x-", "x+", "y-", "y+")


def friction_angle(sigma1: float, sigma3: float) -> float:
    """Mobilised friction angle φ' = asin((σ1 − σ3)/(σ1 + σ3)) in degrees, from the major and minor principal
    effective stresses (cohesionless Mohr–Coulomb)."""
    return math.degrees(math.asin((sigma1 - sigma3) / (sigma1 + sigma3)))


def shear_strain(eps_a: float, eps_v: float) -> float:
    """Triaxial shear strain εq = 2/3 (εa − εr) = εa − εv/3 (εr the radial strain, εv = εa + 2 εr)."""
    return eps_a - eps_v / 3.0


@dataclass
class History:
    """Rows recorded along a test, one per strain increment (columns: :data:`COLUMNS`)."""

    rows: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        k = COLUMNS.index(name)
        return np.array([r[k] for r in self.rows])

    def __len__(self) -> int:
        return len(self.rows)

    def peaks(self, window: int = 2) -> dict:
        """Peak deviator (largest |q|) and peak friction angle, each with its axial strain; the dilatancy at
        the peak friction angle (mean of the rows within ``window`` rows of it, the single-row value being
        noisy) and the largest dilatancy. NaN where the history is too short."""
        nan = math.nan
        if not self.rows:
            return {"q_kPa": nan, "axial_strain": nan, "friction_angle_deg": nan, "friction_angle_axial_strain": nan,
                    "dilatancy_at_peak_friction": nan, "max_dilatancy": nan}
        eps, q, phi, d = (self.column(c) for c in ("axial_strain", "q_kPa", "friction_angle_deg", "dilatancy"))
        k, j = int(np.argmax(np.abs(q))), int(np.argmax(phi))
        near = d[max(j - window, 0):j + window + 1]
        finite = d[np.isfinite(d)]
        return {"q_kPa": float(q[k]), "axial_strain": float(eps[k]), "friction_angle_deg": float(phi[j]),
                "friction_angle_axial_strain": float(eps[j]),
                "dilatancy_at_peak_friction": float(np.nanmean(near)) if np.isfinite(near).any() else nan,
                "max_dilatancy": float(finite.max()) if finite.size else nan}


class Triaxial:
    """A triaxial test on a prepared sample (a :class:`Simulation` whose walls are a box).

    path           : one of :data:`PATHS`
    sigma3         : confining stress σ3 held by the lateral walls in drained paths, Pa (> 0)
    inertial_number: target I; sets the axial strain rate from d50, the grain density and p0
    density        : grain density ρ, kg/m³
    record_every   : axial strain between two recorded rows
    kinetic_limit  : the run stops (runaway kinetic energy) when the kinetic energy exceeds this multiple of
                     the elastic energy stored in the contacts at the start of the test; checked every
                     :data:`CHECK_EVERY` steps. Measured peaks: 3.6e-3 for the 7 530-sphere drained test
                     at 400 kPa and I = 1e-4 (docs/performance.md), so 1 only stops a run that has blown up.
    """

    CHECK_EVERY = 100

    def __init__(self, sim: Simulation, path: str, sigma3: float, inertial_number: float = 1e-4,
                 density: float = 2650.0, record_every: float = 1e-3, servo_gain: float = 0.5,
                 servo_integral: float = 0.01, kinetic_limit: float = 1.0):
        if path not in PATHS:
            raise ValueError(f"path = {path!r}: must be one of {', '.join(PATHS)}")
        self.sim = sim
        self.path = path
        self.drained = path.startswith("drained")
        self.sign = 1.0 if path.endswith("compression") else -1.0
        self.sigma3 = check_number("sigma3", sigma3, 0.0, None, lo_open=True)
        self.inertial_number = check_number("inertial_number", inertial_number, 0.0, 1.0, lo_open=True)
        self.density = check_number("density", density, 0.0, None, lo_open=True)
        self.record_every = check_number("record_every", record_every, 0.0, None, lo_open=True)
        self.kinetic_limit = check_number("kinetic_limit", kinetic_limit, 0.0, None, lo_open=True)
        self.next_record = self.record_every
        w = sim.walls
        self.ext0 = measure.box_extent(w).copy()
        self.volume0 = float(np.prod(self.ext0))
        self.sigma3_0 = float(np.mean(measure.wall_stress(w)[[w.index(n) for n in LATERAL]]))
        self.p0 = float(measure.box_stress(w).mean())
        if self.p0 <= 0.0:
            raise ValueError("sample: the walls carry no stress; prepare (consolidate) the sample first")
        self.d50 = float(np.median(2.0 * sim.particles.size))  # volume-equivalent diameters
        self.strain_rate = self.inertial_number / (self.d50 * math.sqrt(self.density / self.p0))
        self.energy_ref = measure.elastic_energy(sim)
        self.kinetic_ratio_max = 0.0
        self.history = History()
        self.servo = None
        if self.drained:
            self.servo = StressServo(w, {n: self.sigma3 for n in LATERAL},
                                     vmax=20.0 * self.strain_rate * float(self.ext0[:2].max()), gain=servo_gain,
                                     integral=servo_integral)

    # -- kinematics --------------------------------------------------------------------------------
    def axial_strain(self) -> float:
        """ε_a = (H0 − H) / H0, > 0 when the sample shortens."""
        w = self.sim.walls
        lo, hi = w.box_index()
        return float((self.ext0[2] - (w.point[hi[2], 2] - w.point[lo[2], 2])) / self.ext0[2])

    def volumetric_strain(self) -> float:
        """ε_v = (V0 − V) / V0, > 0 in contraction."""
        return float((self.volume0 - measure.box_volume(self.sim.walls)) / self.volume0)

    def drive(self) -> tuple:
        """The walls' drive for :meth:`Simulation.advance`: the z walls close at the strain rate; drained,
        the servo holds σ3 on the lateral walls; undrained, they keep the box volume."""
        v = 0.5 * self.sign * self.strain_rate * self.ext0[2]
        if self.drained:
            return timeloop.drive(timeloop.DRAINED, self.sim.walls, self.servo, v, height0=self.ext0[2])
        return timeloop.drive(timeloop.UNDRAINED, self.sim.walls, None, v, self.volume0, self.ext0[2])

    # -- recording ---------------------------------------------------------------------------------
    def record(self) -> tuple:
        sim, w = self.sim, self.sim.walls
        s = measure.box_stress(w)
        axial, radial = s[2], 0.5 * (s[0] + s[1])
        principal = np.sort(s)[::-1]
        volume = measure.box_volume(w)
        n = measure.porosity(sim.particles, volume)
        p = float(s.mean())
        eps_a, eps_v = self.axial_strain(), self.volumetric_strain()
        row = (eps_a, eps_v, (axial - radial) / 1e3, p / 1e3,
               principal[0] / 1e3, principal[1] / 1e3, principal[2] / 1e3, n / (1.0 - n), n,
               measure.coordination(sim), measure.mechanical_coordination(sim),
               measure.fabric_anisotropy(measure.fabric_tensor(sim)),
               measure.inertial_number(self.strain_rate, self.d50, self.density, p),
               measure.unbalanced_force(sim),
               math.nan if self.drained else (self.sigma3_0 - radial) / 1e3,
               (axial - radial) / p, friction_angle(principal[0], principal[2]), self._dilatancy(eps_a, eps_v))
        self.history.rows.append(row)
        return row

    def _dilatancy(self, eps_a: float, eps_v: float) -> float:
        """d = −Δεv/|Δεq| since the previous row (NaN for the first)."""
        if not self.history.rows:
            return math.nan
        prev = self.history.rows[-1]
        d_q = abs(shear_strain(eps_a, eps_v) - shear_strain(prev[0], prev[1]))
        return -(eps_v - prev[1]) / d_q if d_q > 0.0 else math.nan

    def _check_kinetic(self) -> None:
        p = self.sim.particles
        ratio = measure.kinetic_energy(p) / self.energy_ref
        self.kinetic_ratio_max = max(self.kinetic_ratio_max, ratio)
        if not ratio <= self.kinetic_limit:
            b = int(np.argmax((p.vel**2).sum(axis=1)))
            cause = (f"runaway kinetic energy: {ratio:.3g} × the elastic energy stored at the start "
                     f"(limit kinetic_limit = {self.kinetic_limit:g}); the test is no longer quasi-static: "
                     "the loading is too fast, the time step too large, or the sample has collapsed")
            raise SimulationError(f"step {self.sim.step_count}: {cause} (fastest body {int(p.id[b])})",
                                  self.sim.step_count, (int(p.id[b]),), cause)

    def run(self, axial_strain: float, callback=None, on_check=None) -> History:
        """Load until |ε_a| reaches ``axial_strain`` (> 0 in compression, < 0 in extension).

        ``callback(self, row)`` follows each recorded row; every :data:`CHECK_EVERY` steps (counted by
        the simulation's step number, so that the checks fall on the same steps in a resumed run) the
        kinetic energy is checked and ``on_check(self)`` is called, at a point where the loop can be
        stopped and later resumed exactly."""
        target = check_number("axial_strain", axial_strain, None, None)
        if target == 0.0 or math.copysign(1.0, target) != self.sign:
            want = "> 0 (compression shortens)" if self.sign > 0 else "< 0 (extension lengthens)"
            raise ValueError(f"axial_strain = {axial_strain!r}: must be {want} for path {self.path!r}")
        if not self.history.rows:
            self.record()
        while abs(self.axial_strain()) < abs(target):
            # compiled steps up to the next check, stopping early at the next recorded row or the end
            self.sim.advance(self.CHECK_EVERY - self.sim.step_count % self.CHECK_EVERY, self.drive(),
                             min(self.next_record, abs(target)))
            if abs(self.axial_strain()) >= self.next_record:
                row = self.record()
                self.next_record += self.record_every
                if callback is not None:
                    callback(self, row)
            if self.sim.step_count % self.CHECK_EVERY == 0:
                self._check_kinetic()
                if on_check is not None:
                    on_check(self)
        for k in ("z-", "z+") + LATERAL:
            self.sim.walls.vel[self.sim.walls.index(k)] = 0.0
        return self.history
