"""The compiled time loop (timeloop.run_steps) against steps taken one call at a time, and its wall drives
against the Python drives they replace: the same arithmetic in the same order, so every comparison is
to the bit (a fixed time step, so that a rebuild inside a run cannot change dt between the two)."""

import copy

import numpy as np
import pytest

from grainlab.engine import measure, timeloop
from grainlab.engine.servo import StressServo
from grainlab.lab.triaxial import Triaxial
from grainlab.engine.walls import constant_volume, set_axial


def _state(sim):
    p, c, w = sim.particles, sim.contacts, sim.walls
    return [a.copy() for a in (p.pos, p.vel, p.omega, p.quat, w.point, w.vel, w.force, c.fs, c.mom)] + [
        sim.step_count, sim.time, sim.rebuilds]


def _assert_same(a, b):
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.fixture()
def shaken(confined_packing):
    """The confined packing with random velocities, so that bodies leave their skin within a few hundred
    steps (rebuilds inside a compiled run), at a fixed time step."""
    sim = copy.deepcopy(confined_packing)
    sim.dt = 0.5 * sim.critical_timestep()
    rng = np.random.default_rng(3)
    sim.particles.vel[:] = rng.normal(scale=0.3, size=sim.particles.vel.shape)
    return sim


def test_one_run_of_many_steps_equals_single_steps(shaken):
    a, b = shaken, copy.deepcopy(shaken)
    r0 = a.rebuilds
    assert a.advance(600) == 600
    for _ in range(600):
        b.step()
    assert a.rebuilds > r0 + 3  # the run returned to Python for rebuilds and went on
    _assert_same(_state(a), _state(b))


def test_the_compiled_servo_equals_the_python_servo(shaken):
    a, b = shaken, copy.deepcopy(shaken)
    targets = dict.fromkeys(a.walls.names, 150e3)
    sa, sb = (StressServo(s.walls, targets, vmax=0.02, gain=0.5, integral=0.01) for s in (a, b))
    a.advance(500, timeloop.drive(timeloop.SERVO, a.walls, sa))
    for _ in range(500):
        sb.update(b.dt)
        b.step()
    assert np.abs(sa.v_i).max() > 0.0  # the servo did drive the walls
    _assert_same(_state(a) + [sa.v_i], _state(b) + [sb.v_i])


@pytest.mark.parametrize("path", ["drained-compression", "undrained-extension"])
def test_the_compiled_triaxial_drives_equal_the_python_drives(shaken, path):
    shaken.particles.vel[:] = 0.0
    a, b = shaken, copy.deepcopy(shaken)
    ta, tb = (Triaxial(s, path, sigma3=100e3, inertial_number=1e-2) for s in (a, b))
    lo, hi = b.walls.box_index()
    v = 0.5 * tb.sign * tb.strain_rate * tb.ext0[2]
    a.advance(400, ta.drive())
    for _ in range(400):
        if tb.drained:
            set_axial(b.walls.vel, lo, hi, v)
            tb.servo.update(b.dt)
        else:
            constant_volume(b.walls.vel, b.walls.point, lo, hi, v, b.dt, tb.volume0)
        b.step()
    assert abs(ta.axial_strain()) > 1e-5
    _assert_same(_state(a), _state(b))
    if not ta.drained:
        assert measure.box_volume(a.walls) == pytest.approx(ta.volume0, rel=1e-12)


def test_a_run_stops_at_the_first_step_that_reaches_the_strain(shaken):
    shaken.particles.vel[:] = 0.0
    a, b = shaken, copy.deepcopy(shaken)
    ta, tb = (Triaxial(s, "drained-compression", sigma3=100e3, inertial_number=1e-2) for s in (a, b))
    stop = 2e-4
    done = a.advance(10**6, ta.drive(), stop)
    assert 0 < done < 10**6 and ta.axial_strain() >= stop
    b.advance(done - 1, tb.drive())  # one step fewer, without the stop
    assert tb.axial_strain() < stop
    b.advance(1, tb.drive())
    _assert_same(_state(a), _state(b))


def _closing_box():
    """27 spheres on a lattice in a box whose z walls close at 0.5 m/s, at a fixed time step."""
    import grainlab as gl

    g = np.arange(3) * 2.2e-3 + 2e-3
    pos = np.array([[x, y, z] for x in g for y in g for z in g])
    w = gl.box([0, 0, 0], [8.4e-3] * 3)
    sim = gl.Simulation(gl.spheres(pos, np.full(len(pos), 1e-3)), w, gl.ContactLaw(), dt=1e-7)
    lo, hi = w.box_index()
    w.vel[lo[2], 2], w.vel[hi[2], 2] = 0.5, -0.5
    return sim


def test_the_strain_stop_holds_on_a_step_that_also_calls_for_a_rebuild():
    """The step that reaches the strain is the one the run stops after, even when that step also
    flags a rebuild (the rebuild event must not hide the strain)."""
    base = _closing_box()
    h0 = float(measure.box_extent(base.walls)[2])
    probe = copy.deepcopy(base)
    for k in range(1, 5000):  # the first step after which a list must be rebuilt
        probe.step()
        if probe._needs_rebuild or probe._needs_wall_rebuild:
            break
    assert k < 5000
    strain = (h0 - measure.box_extent(probe.walls)[2]) / h0
    drv = timeloop.drive(timeloop.SERVO, base.walls, None, height0=h0)  # a box drive without a servo
    assert base.advance(10**5, drv, strain) == k
    _assert_same(_state(base), _state(probe))


def test_a_strain_stop_needs_a_drive_of_the_box():
    sim = _closing_box()
    with pytest.raises(ValueError, match=r"strain_stop = 0.5: a run can stop on a strain only with a drive"):
        sim.advance(100, None, 0.5)
    assert sim.step_count == 0


def test_advance_refuses_a_negative_step_count():
    sim = _closing_box()
    with pytest.raises(ValueError, match=r"steps = -1: must be a finite number in \[0, inf\)"):
        sim.advance(-1)
    assert sim.advance(0) == 0 and sim.step_count == 0
