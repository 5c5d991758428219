"""Bad input gets a ValueError naming the field, the value and the range; blow-ups stop with a diagnosis."""

import math

import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure


def _pair(**kw):
    return gl.spheres([[0, 0, 0], [2.5e-3, 0, 0]], [1e-3, 1e-3], **kw)


@pytest.mark.parametrize("radius,match", [
    ([1e-3, 0.0], r"radius\[1\] = 0.0: must be > 0"),
    ([1e-3, -1e-3], r"radius\[1\] = -0.001: must be > 0"),
    ([math.nan, 1e-3], r"radius\[0\] = nan: must be finite"),
])
def test_bad_radius(radius, match):
    with pytest.raises(ValueError, match=match):
        gl.spheres([[0, 0, 0], [1, 0, 0]], radius)


@pytest.mark.parametrize("density,match", [(0.0, r"density\[0\] = 0.0: must be > 0"),
                                           (math.nan, r"density\[0\] = nan: must be finite"),
                                           (-2650.0, r"density\[0\] = -2650.0: must be > 0")])
def test_bad_density_hence_mass(density, match):
    with pytest.raises(ValueError, match=match):
        _pair(density=density)


def test_bad_positions_and_radius_count():
    with pytest.raises(ValueError, match=r"pos\[1, 2\] = inf: must be finite"):
        gl.spheres([[0, 0, 0], [1, 0, math.inf]], [1e-3, 1e-3])
    with pytest.raises(ValueError, match=r"radius: 1 values for 2 positions"):
        gl.spheres([[0, 0, 0], [1, 0, 0]], [1e-3])


@pytest.mark.parametrize("dt,match", [(0.0, r"dt = 0.0: must be a finite number in \(0, "),
                                      (-1e-7, r"dt = -1e-07: must be"),
                                      (math.nan, r"dt = nan: must be"),
                                      (1.0, r"dt = 1.0: must be a finite number in \(0, [0-9.e-]+\]")])
def test_bad_time_step_including_above_critical(dt, match):
    with pytest.raises(ValueError, match=match):
        gl.Simulation(_pair(), dt=dt)


def test_time_step_at_the_critical_estimate_is_accepted():
    sim = gl.Simulation(_pair())
    crit = sim.critical_timestep()
    assert gl.Simulation(_pair(), dt=crit).dt == crit
    with pytest.raises(ValueError, match="dt = "):
        gl.Simulation(_pair(), dt=crit * 1.0001)


@pytest.mark.parametrize("kw,match", [({"damping": 1.0}, r"damping = 1.0: .*\[0, 1\)"),
                                      ({"damping": -0.1}, r"damping = -0.1"),
                                      ({"safety": 0.0}, r"safety = 0.0: .*\(0, 1\]"),
                                      ({"skin": -1e-4}, r"skin = -0.0001"),
                                      ({"max_overlap": 0.0}, r"max_overlap = 0.0"),
                                      ({"gravity": (0, 0)}, r"gravity = \(0, 0\): must be a vector of 3 numbers")])
def test_bad_simulation_options(kw, match):
    with pytest.raises(ValueError, match=match):
        gl.Simulation(_pair(), **kw)


def test_overlapping_walls():
    with pytest.raises(ValueError, match=r"walls 'x-' and 'x\+' overlap: gap = -0.001 m, must be > 0"):
        gl.box([0, 0, 0], [-1e-3, 1, 1])
    with pytest.raises(ValueError, match=r"walls 'a' and 'b' overlap"):
        gl.walls([[0, 0, 0], [0, 0, 0]], [[0, 0, 1], [0, 0, -1]], ["a", "b"])
    with pytest.raises(ValueError, match=r"wall 'a' normal = .*must be a non-zero vector"):
        gl.walls([[0, 0, 0]], [[0, 0, 0]], ["a"])
    with pytest.raises(ValueError, match=r"wall mu = -1: must be"):
        gl.box([0, 0, 0], [1, 1, 1], mu=-1)


def test_body_behind_a_wall():
    with pytest.raises(ValueError, match=r"body 1 at .* is behind wall 'x\+'"):
        gl.Simulation(_pair(), gl.box([-1e-2] * 3, [2e-3, 1e-2, 1e-2]))


def test_excessive_overlap_stops_with_a_diagnosis():
    p = gl.spheres([[0, 0, 0], [2.2e-3, 0, 0]], [1e-3, 1e-3], vel=[[50.0, 0, 0], [-50.0, 0, 0]])
    sim = gl.Simulation(p, law=gl.ContactLaw(), damping=0.0, max_overlap=0.1)
    with pytest.raises(gl.SimulationError, match=r"step \d+: bodies 0 and 1: overlap .* exceeds max_overlap = 0.1") as e:
        sim.run(1000)
    assert e.value.bodies == (0, 1)
    assert "too fast" in e.value.cause and "fastest body" in e.value.cause
    assert np.isfinite(p.pos).all() and np.isfinite(p.vel).all()  # stopped before producing NaNs


def test_wall_overlap_stops_with_a_diagnosis():
    p = gl.spheres([[0, 0, 1.05e-3]], [1e-3], vel=[[0, 0, -80.0]])
    sim = gl.Simulation(p, gl.walls([[0, 0, 0]], [[0, 0, 1]], ["floor"]), max_overlap=0.1)
    with pytest.raises(gl.SimulationError, match=r"body 0 and wall 'floor': overlap"):
        sim.run(1000)


def test_non_finite_state_stops_with_a_diagnosis():
    sim = gl.Simulation(_pair())
    sim.run(3)
    sim.particles.vel[1, 0] = math.nan
    with pytest.raises(gl.SimulationError, match=r"step 4: body 1: non-finite position or velocity"):
        sim.run(5)


def test_run_arguments():
    sim = gl.Simulation(_pair())
    with pytest.raises(ValueError, match=r"steps = -1: must be"):
        sim.run(-1)
    with pytest.raises(ValueError, match=r"every = 0: must be"):
        sim.run(1, every=0)


def test_starting_overlaps_are_refused():
    with pytest.raises(ValueError, match=r"bodies 0 and 1 start with an overlap of 0.6 of the smaller radius: "
                                         r"must be <= max_overlap = 0.5"):
        gl.Simulation(gl.spheres([[0, 0, 0], [1.4e-3, 0, 0]], [1e-3, 1e-3]))
    with pytest.raises(ValueError, match=r"bodies 0 and 1 start with an overlap of 2"):
        gl.Simulation(gl.spheres([[0, 0, 0], [0, 0, 0]], [1e-3, 1e-3]))
    with pytest.raises(ValueError, match=r"body 0 starts with an overlap of 0.6 of its radius with wall 'floor'"):
        gl.Simulation(gl.spheres([[0, 0, 0.4e-3]], [1e-3]), gl.walls([[0, 0, 0]], [[0, 0, 1]], ["floor"]))


def test_replacing_the_law_rederives_or_rechecks_the_time_step():
    sim = gl.Simulation(_pair())
    dt = sim.dt
    sim.law = gl.ContactLaw(emod=4 * 450e6)
    assert sim.dt == pytest.approx(dt / 2, rel=1e-12)  # auto: dt ∝ 1/sqrt(Emod)
    sim.dt = sim.dt  # fixed from now on
    with pytest.raises(gl.SimulationError, match="exceeds the critical estimate"):
        sim.law = gl.ContactLaw(emod=16 * 450e6)
    with pytest.raises(ValueError, match=r"law = 3: must be a grainlab.ContactLaw"):
        sim.law = 3


def test_measurement_volumes_are_checked():
    sim = gl.Simulation(_pair())
    with pytest.raises(ValueError, match=r"volume = 0.0: must be"):
        measure.love_weber_stress(sim, 0.0)
    with pytest.raises(ValueError, match=r"volume = -1.0: must be"):
        measure.porosity(sim.particles, -1.0)
