"""The compiled time loop: many steps in one call from Python.

A step is: the wall drive (none, stress servo, drained or constant-volume triaxial), the interaction
kernel and the wall totals, the integrator, the walls' motion. :func:`run_steps` repeats it and returns
at the first of these events, for Python to act on (:meth:`grainlab.engine.simulation.Simulation.advance`):

- ``DONE``: the steps asked for are done;
- ``REBUILD`` / ``WALL_REBUILD``: after this step a body left its skin, or a wall moved half a skin;
  the lists are rebuilt before the next step;
- ``OVERLAP``: a contact overlaps beyond max_overlap; no body or wall has moved yet in this step
  (the wall velocities and the contact histories of the step are already updated);
- ``NONFINITE``: the step left a non-finite state.

It also returns after the step where |ε_a| of the box reaches the strain asked for (a recorded row,
the end), with whichever event that step had besides (DONE or a rebuild).

So Python runs once per event, not once per step: its per-step cost (dispatch of three kernels with
37 arguments, the drive, the strain checks) was 60–80 µs of a 0.8 ms step in the triaxial loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainlab.engine.integrator import advance, advance_rigid
from grainlab.engine.interaction import polyhedron_forces, sphere_forces, wall_totals
from grainlab.engine.servo import servo_velocities
from grainlab.engine.walls import constant_volume, move, set_axial, wall_shift

DONE, REBUILD, WALL_REBUILD, OVERLAP, NONFINITE = range(5)
FREE, SERVO, DRAINED, UNDRAINED = range(4)  # drive modes


def drive(mode: int = FREE, walls=None, servo=None, axial_v: float = 0.0, volume0: float = 0.0,
          height0: float | None = None) -> tuple:
    """The drive of a run of steps, as :func:`run_steps` takes it. ``SERVO``: ``servo`` (a
    :class:`grainlab.engine.servo.StressServo`) holds its walls; ``DRAINED``: the z walls of the box close at
    ±``axial_v`` (m/s) and the servo holds the lateral ones; ``UNDRAINED``: the z walls at ±``axial_v``,
    the lateral walls keep the box volume at ``volume0``. ``height0``: the box height for ε_a (None:
    the present one). A FREE drive has no box, so a run with it cannot stop on a strain."""
    lo, hi = walls.box_index() if mode != FREE else (np.zeros(3, np.int64), np.zeros(3, np.int64))
    if height0 is None:
        height0 = float(walls.point[hi[2], 2] - walls.point[lo[2], 2]) if mode != FREE else 1.0
    if servo is None:
        index, target, gain, integral, vmax, v_i = np.zeros(0, np.int64), np.zeros(0), 0.0, 0.0, 0.0, np.zeros(0)
    else:
        index, target, gain, integral, vmax, v_i = (servo.index, servo.target, servo.gain, servo.integral,
                                                    servo.vmax, servo.v_i)
    return (mode, float(axial_v), lo, hi, index, target, float(gain), float(integral), float(vmax), v_i,
            float(volume0), float(height0))


@njit(cache=True)
def contact_forces(rigid, b, s, c, w, law, dt, max_overlap, narrow_tol, scratch):
    """The interaction kernel of the body kind and the wall totals; returns (rows beyond max_overlap,
    failed narrow-phase queries). Tuples: ``b`` bodies, ``s`` shapes, ``c`` contact store, ``w`` walls,
    ``law`` (Emod, Kn/Ks, μ, μr), laid out by :meth:`grainlab.engine.simulation.Simulation._tuples`."""
    pos, vel, omega, quat, force, torque, mass, radius, size, shape, gravity = (b[0], b[1], b[2], b[4], b[5], b[6],
                                                                                b[7], b[10], b[11], b[12], b[13])
    (pi, pj, row_start, fs, mom, f, tj, cp, nrm, hint, gap, ov, cn, wall_start, wp, ww, wfs, wmom, wf, wc, wkn, whint,
     wov) = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[15], c[16], c[17],
             c[18], c[19], c[20], c[21], c[22], c[23], c[24])
    point, normal, wvel, wmu, wmur, wforce, wstiff = w
    emod, kn_ks, mu, mu_r = law
    fail = 0
    if rigid:
        bad, fail = polyhedron_forces(pos, vel, omega, quat, radius, size, shape, mass, gravity, s[0], s[1], s[2],
                                      s[3], s[4], pj, row_start, fs, mom, f, tj, cp, nrm, hint, gap, ov, cn,
                                      wall_start, ww, wfs, wmom, wf, wc, wkn, whint, wov, point, normal, wvel, wmu,
                                      emod, kn_ks, mu, dt, max_overlap, narrow_tol, force, torque)
    else:
        bad = sphere_forces(pos, vel, omega, radius, mass, gravity, pi, pj, row_start, fs, mom, f, tj, wall_start,
                            wp, ww, wfs, wmom, wf, wc, wkn, point, normal, wvel, wmu, wmur, emod, kn_ks, mu, mu_r, dt,
                            max_overlap, force, torque, scratch)
    wall_totals(ww, wf, wkn, wforce, wstiff)
    return bad, fail


@njit(cache=True)
def run_steps(steps, strain_stop, rigid, b, s, c, w, law, dt, damping, max_overlap, narrow_tol, skin, time,
              ref_pos, ref_wall, scratch, drv):
    """Up to ``steps`` steps; returns (steps done, event, time, failed narrow-phase queries, whether the
    last step reached ``strain_stop``). ``time`` is the
    simulated time, advanced by dt per step; ``drv``: :func:`drive`; ``strain_stop``: |ε_a| at which
    to stop (inf: never; finite only with a drive of a box)."""
    mode, axial_v, lo, hi, index, target, gain, integral, vmax, v_i, volume0, height0 = drv
    pos, vel, omega, angmom, quat, force, torque, mass, inertia, mass_scale = (b[0], b[1], b[2], b[3], b[4], b[5],
                                                                               b[6], b[7], b[8], b[9])
    f, tj, back_start, back = c[5], c[6], c[13], c[14]
    point, normal, wvel, wforce, wstiff = w[0], w[1], w[2], w[5], w[6]
    limit2 = 0.25 * skin * skin
    k = 0
    event = DONE
    fails = 0
    strained = False
    while k < steps:
        if mode == DRAINED:
            set_axial(wvel, lo, hi, axial_v)
        if mode == SERVO or mode == DRAINED:
            servo_velocities(wforce, normal, point, lo, hi, index, target, wstiff, gain, integral, vmax, v_i, wvel,
                             dt)
        elif mode == UNDRAINED:
            constant_volume(wvel, point, lo, hi, axial_v, dt, volume0)
        bad, fail = contact_forces(rigid, b, s, c, w, law, dt, max_overlap, narrow_tol, scratch)
        fails += fail
        if bad:
            event = OVERLAP
            break
        if rigid:
            moved, nonfinite = advance_rigid(pos, vel, omega, angmom, quat, force, torque, mass, inertia, mass_scale,
                                             back_start, back, f, tj, damping, dt, ref_pos, limit2)
        else:
            moved, nonfinite = advance(pos, vel, omega, force, torque, mass, inertia, mass_scale, back_start, back, f,
                                       tj, damping, dt, ref_pos, limit2)
        move(point, wvel, dt)
        k += 1
        time += dt
        if nonfinite:
            event = NONFINITE
            break
        if strain_stop < math.inf:
            strained = abs((height0 - (point[hi[2], 2] - point[lo[2], 2])) / height0) >= strain_stop
        if moved:
            event = REBUILD
        elif point.shape[0] and wall_shift(point, ref_wall, normal) > 0.5 * skin:
            event = WALL_REBUILD
        if event != DONE or strained:
            break
    return k, event, time, fails, strained
