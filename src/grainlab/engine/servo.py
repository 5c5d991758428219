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
from numba import njit

from grainlab.engine.measure import wall_stress
from grainlab.validate import check_number
from grainlab.engine.walls import Walls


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
        lo, hi = w.box_index()
        servo_velocities(w.force, w.normal, w.point, lo, hi, self.index, self.target, w.stiffness, self.gain,
                         self.integral, self.vmax, self.v_i, w.vel, dt)


@njit(cache=True)
def servo_velocities(force, normal, point, lo, hi, index, target, stiffness, gain, integral, vmax, v_i, vel, dt):
    """The rule of the module docstring for each controlled wall of an axis-aligned box, in place on
    ``v_i`` and ``vel`` (compiled: it runs every step, and a dozen NumPy calls on six walls cost more
    than the arithmetic)."""
    e0 = point[hi[0], 0] - point[lo[0], 0]
    e1 = point[hi[1], 1] - point[lo[1], 1]
    e2 = point[hi[2], 2] - point[lo[2], 2]
    for q in range(index.shape[0]):
        w = index[q]
        axis = 0
        for a in range(1, 3):
            if abs(normal[w, a]) > abs(normal[w, axis]):
                axis = a
        area = e1 * e2 if axis == 0 else (e0 * e2 if axis == 1 else e0 * e1)
        sigma = -(force[w, 0] * normal[w, 0] + force[w, 1] * normal[w, 1] + force[w, 2] * normal[w, 2]) / area
        if stiffness[w] > 0.0:
            prop = gain * (target[q] - sigma) * area / stiffness[w] / dt
            v_i[q] = min(max(v_i[q] + integral * prop, -vmax), vmax)
            speed = min(max(v_i[q] + prop, -vmax), vmax)
        else:  # no contact: towards the bodies at the cap
            v_i[q] = 0.0
            speed = vmax
        for a in range(3):
            vel[w, a] = speed * normal[w, a]

