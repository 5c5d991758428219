"""Stress-controlled walls (servo), after YADE's TriaxialStressController.

Each controlled wall moves along its normal at

    v = v_i + gain · (σ_target − σ_wall) · A / (Σ k_n · dt),   v_i ← v_i + integral · (that P term),

clipped to |v| ≤ v_max, where Σ k_n is the sum of the normal stiffnesses of its contacts (reported by
the engine): with gain 1 the wall would close the force error in one step if the packing behind it
were a fixed spring. The integral part v_i learns the steady wall speed of a sample that keeps
deforming (triaxial loading), removing the stress lag a proportional servo keeps there. A wall
without contacts moves at v_max towards the bodies.
"""

from __future__ import annotations

import numpy as np

from .measure import wall_stress
from .validate import check_number
from .walls import Walls, box_face_areas


class StressServo:
    """Drive the named walls of a box towards target normal stresses (Pa, compression positive)."""

    def __init__(self, walls: Walls, targets: dict, vmax: float, gain: float = 0.5, integral: float = 0.0):
        self.walls = walls
        self.index = np.array([walls.index(name) for name in targets], dtype=np.int64)
        self.target = np.array([check_number(f"target stress on wall {name!r}", v, 0.0, None, lo_open=True)
                                for name, v in targets.items()])
        self.vmax = check_number("vmax", vmax, 0.0, None, lo_open=True)
        self.gain = check_number("gain", gain, 0.0, 1.0, lo_open=True)
        self.integral = check_number("integral", integral, 0.0, 1.0)
        self.v_i = np.zeros(len(self.index))

    def stress(self) -> np.ndarray:
        return wall_stress(self.walls)[self.index]

    def error(self) -> np.ndarray:
        """Relative stress error of each controlled wall."""
        return (self.stress() - self.target) / self.target

    def update(self, dt: float) -> None:
        w = self.walls
        sigma = wall_stress(w)[self.index]
        area = box_face_areas(w)[self.index]
        k = w.stiffness[self.index]
        loaded = k > 0.0
        prop = self.gain * (self.target - sigma) * area / np.where(loaded, k, 1.0) / dt
        self.v_i = np.where(loaded, np.clip(self.v_i + self.integral * prop, -self.vmax, self.vmax), 0.0)
        speed = np.clip(np.where(loaded, self.v_i + prop, self.vmax), -self.vmax, self.vmax)
        w.vel[self.index] = speed[:, None] * w.normal[self.index]

