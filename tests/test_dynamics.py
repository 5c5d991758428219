"""Whole-engine checks against closed-form solutions and conservation laws."""

import math

import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure
from grainlab.engine.law import pair_stiffness, wall_stiffness

G = 9.81
RHO = 2650.0


def _mass(r):
    return RHO * 4.0 / 3.0 * math.pi * r**3


@pytest.mark.parametrize("r1,r2", [(1e-3, 1e-3), (1e-3, 1.6e-3)])
def test_head_on_collision_duration_and_energy(r1, r2):
    """Undamped linear spring: contact lasts π·sqrt(m*/Kn), and the kinetic energy comes back."""
    v0 = 0.05
    p = gl.spheres([[0, 0, 0], [r1 + r2 + 1e-6, 0, 0]], [r1, r2], vel=[[v0, 0, 0], [-v0, 0, 0]])
    sim = gl.Simulation(p, law=gl.ContactLaw(mu=0.6, mu_r=0.38), damping=0.0)
    sim.dt = sim.critical_timestep() / 100.0
    kn = pair_stiffness(450e6, 3.0, r1, r2)[0]
    m1, m2 = _mass(r1), _mass(r2)
    mstar = m1 * m2 / (m1 + m2)
    e0 = measure.kinetic_energy(p)
    in_contact = 0
    for _ in range(20000):
        sim.step()
        in_contact += bool(np.any(sim.contacts.f != 0.0))
        if in_contact and not np.any(sim.contacts.f != 0.0):
            break
    duration = in_contact * sim.dt
    expected = math.pi * math.sqrt(mstar / kn)
    assert duration == pytest.approx(expected, rel=0.01)  # spec: 1 %; the step resolves it to dt/T ≈ 0.3 %
    assert measure.kinetic_energy(p) == pytest.approx(e0, rel=1e-3)  # restitution 1 up to O(dt) of leapfrog
    assert np.all(sim.contacts.fs == 0.0)  # history dropped once the contact opened


def _resting_sphere(r, law, wall_mu=0.6, wall_mur=0.38, damping=0.7):
    kn = wall_stiffness(law.emod, law.kn_ks, r)[0]
    overlap = _mass(r) * G / kn
    walls = gl.walls([[0, 0, 0]], [[0, 0, 1]], ["floor"], mu=wall_mu, mu_r=wall_mur)
    p = gl.spheres([[0, 0, r - overlap]], [r])
    return gl.Simulation(p, walls, law, damping=damping, gravity=(0, 0, -G)), overlap


def test_sphere_resting_on_wall_has_overlap_mg_over_kn():
    r = 1e-3
    sim, expected = _resting_sphere(r, gl.ContactLaw())
    sim.particles.pos[0, 2] = r + 0.2 * r  # drop it from a small height and let damping settle it
    sim.run(20000)
    overlap = r - sim.particles.pos[0, 2]
    assert overlap == pytest.approx(expected, rel=1e-6)  # static: only round-off and residual motion remain
    assert sim.walls.force[0, 2] == pytest.approx(-_mass(r) * G, rel=1e-6)
    assert sim.walls.stiffness[0] == pytest.approx(wall_stiffness(450e6, 3.0, r)[0], rel=1e-15)


def test_sphere_sliding_on_wall_decelerates_at_mu_g_then_rolls_at_five_sevenths():
    r, mu, v0 = 1e-3, 0.4, 0.02
    sim, _ = _resting_sphere(r, gl.ContactLaw(mu_r=0.0), wall_mu=mu, wall_mur=0.0, damping=0.0)
    sim.dt = sim.critical_timestep() / 20.0
    sim.particles.vel[0, 0] = v0
    t_slip = (2.0 / 7.0) * v0 / (mu * G)  # sliding ends when v = ω r
    n_slip = int(t_slip / sim.dt)
    v = np.empty(2 * n_slip)
    for k in range(v.size):
        sim.step()
        v[k] = sim.particles.vel[0, 0]
    t = (np.arange(v.size) + 1) * sim.dt
    sliding = slice(n_slip // 10, n_slip * 8 // 10)
    decel = -np.polyfit(t[sliding], v[sliding], 1)[0]
    assert decel == pytest.approx(mu * G, rel=0.01)
    rolling = v[n_slip * 11 // 10:]
    assert rolling.mean() == pytest.approx(5.0 / 7.0 * v0, rel=0.01)
    w = sim.particles.omega[0, 1]
    assert w * r == pytest.approx(5.0 / 7.0 * v0, rel=0.01)  # rolls without slip


def test_sphere_rolling_on_wall_stops_where_the_rolling_law_says():
    """Pure rolling under a constant resisting moment μr·m·g·R: (m + I/R²) a = μr m g → d = 0.7 v0²/(μr g)."""
    r, mu_r, v0 = 1e-3, 0.38, 0.01
    sim, _ = _resting_sphere(r, gl.ContactLaw(), wall_mu=0.6, wall_mur=mu_r, damping=0.0)
    sim.dt = sim.critical_timestep() / 10.0
    sim.particles.vel[0, 0] = v0
    sim.particles.omega[0, 1] = v0 / r
    x0 = sim.particles.pos[0, 0]
    expected = 0.7 * v0**2 / (mu_r * G)
    for _ in range(int(3.0 * expected / v0 / sim.dt)):
        sim.step()
        if sim.particles.vel[0, 0] <= 0.0:
            break
    else:
        pytest.fail("the sphere never stopped")
    # the elastic parts (rolling spring μr m g /(Ks R) ≈ 1e-7 rad, overlap change) are below 1e-4 of d
    assert sim.particles.pos[0, 0] - x0 == pytest.approx(expected, rel=0.01)


def _gas(n=150, seed=0, mu=0.6, mu_r=0.38):
    rng = np.random.default_rng(seed)
    side = 0.02
    k = int(math.ceil(n ** (1 / 3)))
    grid = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)[:n]
    pos = (grid + 0.5) * side / k
    radius = rng.uniform(1e-3, 1.7e-3, n) * (side / k / 2 / 1.8e-3)
    vel = rng.normal(0, 1.0, (n, 3))
    omega = rng.normal(0, 200.0, (n, 3))
    p = gl.spheres(pos, radius, vel=vel, omega=omega)
    return gl.Simulation(p, law=gl.ContactLaw(mu=mu, mu_r=mu_r), damping=0.0)


def _count_contacts(counter):
    def callback(sim):
        counter[0] += int(np.any(sim.contacts.f != 0.0, axis=1).sum())
    return callback


def test_momentum_conserved_in_a_wall_free_cloud():
    sim = _gas()
    p = sim.particles
    p0 = (p.mass[:, None] * p.vel).sum(axis=0)
    scale = (p.mass * np.linalg.norm(p.vel, axis=1)).sum()
    l0 = (p.mass[:, None] * np.cross(p.pos, p.vel)).sum(axis=0) + (p.inertia * p.omega).sum(axis=0)
    collisions = [0]
    sim.run(4000, _count_contacts(collisions))
    assert collisions[0] > 500  # contact-steps (≈ 5 per collision): about a hundred collisions
    p1 = (p.mass[:, None] * p.vel).sum(axis=0)
    np.testing.assert_allclose(p1, p0, atol=1e-13 * scale)  # pairwise-opposite forces: round-off only
    l1 = (p.mass[:, None] * np.cross(p.pos, p.vel)).sum(axis=0) + (p.inertia * p.omega).sum(axis=0)
    lscale = (p.mass * np.linalg.norm(np.cross(p.pos, p.vel), axis=1)).sum()
    # torques balance exactly; leapfrog's staggered x and v leave an O(dt) drift, well below 1e-4
    np.testing.assert_allclose(l1, l0, atol=1e-4 * lscale)


def test_energy_conserved_without_damping_and_friction():
    sim = _gas(mu=0.0, mu_r=0.0)
    sim.dt = sim.critical_timestep() / 5.0
    e0 = measure.kinetic_energy(sim.particles)
    energies = []
    contacts = [0]
    for _ in range(60):
        sim.run(100, _count_contacts(contacts))
        energies.append(measure.kinetic_energy(sim.particles) + measure.elastic_energy(sim))
    assert contacts[0] > 1000
    assert sim.contacts.n_pairs and sim.rebuilds > 1
    np.testing.assert_allclose(energies, e0, rtol=5e-3)  # leapfrog: bounded O(dt²) energy error


def test_history_survives_neighbour_list_rebuilds():
    """A sheared contact keeps its history when a new pair enters the list ahead of it."""
    r = 1e-3
    # bodies 1 and 2 form a column squeezed between a floor and a lid; 2 slides and spins on 1
    walls = gl.walls([[0, 0, 0], [0, 0, 4 * r - 3e-6]], [[0, 0, 1], [0, 0, -1]], ["floor", "lid"], mu=0.0, mu_r=0.0)
    p = gl.spheres([[0.0, 0.01, r], [0, 0, r - 1e-6], [0, 0, 3 * r - 2e-6]], [r, r, r],
                   vel=[[0, 0, 0], [0, 0, 0], [1e-3, 0, 0]], omega=[[0, 0, 0], [0, 0, 0], [0, 1.0, 0]])
    sim = gl.Simulation(p, walls, gl.ContactLaw(mu=10.0, mu_r=10.0), damping=0.0)
    sim.run(20)
    c = sim.contacts
    assert (c.pi.tolist(), c.pj.tolist()) == ([1], [2])
    fs, mom = c.fs[0].copy(), c.mom[0].copy()
    assert np.linalg.norm(fs) > 0 and np.linalg.norm(mom) > 0
    p.pos[0] = [-2 * r - 0.5 * sim.skin, 0, r]  # body 0 now within the skin of body 1, not touching
    sim.rebuild()
    assert (c.pi.tolist(), c.pj.tolist()) == ([0, 1], [1, 2])  # the sheared pair moved to row 1
    np.testing.assert_array_equal(c.fs[1], fs)
    np.testing.assert_array_equal(c.mom[1], mom)
    np.testing.assert_array_equal(c.fs[0], 0.0)


def test_wall_outputs_stay_consistent_while_a_wall_moves():
    """Wall-list rebuilds (moving lid) never hide the wall contacts from the measurements."""
    r = 1e-3
    walls = gl.box([-5e-3, -5e-3, 0.0], [5e-3, 5e-3, 2 * r + 0.5e-3])
    walls.vel[walls.index("z+")] = [0, 0, -0.1]
    p = gl.spheres([[0, 0, r - 1e-7], [2.5e-3, 0, r - 1e-7]], [r, r])
    sim = gl.Simulation(p, walls, gl.ContactLaw(), gravity=(0, 0, -G))
    wall_rebuilds = 0
    touched = False
    for _ in range(20000):
        ref = sim._ref_wall.copy()
        sim.step()
        wall_rebuilds += not np.array_equal(ref, sim._ref_wall)
        c = sim.contacts
        total = np.zeros((walls.n, 3))
        np.add.at(total, c.ww, -c.wf)
        np.testing.assert_allclose(total, walls.force, rtol=1e-12, atol=1e-18)
        if walls.force[walls.index("z+"), 2] > 0:
            touched = True
            break
    assert wall_rebuilds > 3 and touched
    v = measure.box_volume(walls)
    assert np.isfinite(measure.love_weber_stress(sim, v)).all()


def test_deterministic_across_thread_counts():
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs at least 2 threads to compare with 1")

    def run(threads):
        numba.set_num_threads(threads)
        try:
            sim = _gas(seed=4)
            sim.run(1500)
            return sim.particles.pos.copy(), sim.particles.omega.copy()
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)

    a = run(1)
    b = run(numba.config.NUMBA_NUM_THREADS)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_love_weber_equals_wall_stress_in_a_static_packing(confined_packing):
    sim = confined_packing
    v = measure.box_volume(sim.walls)
    walls = measure.box_stress(sim.walls)
    lw = np.diag(measure.love_weber_stress(sim, v))
    np.testing.assert_allclose(lw, walls, rtol=0.02)
    assert measure.unbalanced_force(sim) < 1e-3  # static: the fixture relaxed it with the walls fixed
    assert walls.min() > 50e3  # and it still carries load


def test_density_scaling_keeps_statics_and_allows_a_larger_step():
    """Scaled inertia (not weight): the resting overlap is still m·g/Kn with a 10x larger time step."""
    r = 1e-3
    sim, expected = _resting_sphere(r, gl.ContactLaw())
    dt = 10.0 * sim.critical_timestep()
    sim.scale_density(dt)
    assert sim.dt == dt
    assert sim.particles.mass_scale[0] == pytest.approx((10.0 / sim.safety) ** 2, rel=1e-12)
    assert sim.critical_timestep() == pytest.approx(dt / sim.safety, rel=1e-12)
    sim.particles.pos[0, 2] += 1e-3 * r  # falls at g / mass_scale: 1 µm takes about 400 steps
    sim.run(3000)
    assert r - sim.particles.pos[0, 2] == pytest.approx(expected, rel=1e-6)
    with pytest.raises(ValueError, match=r"dt = 0.0: must be"):
        sim.scale_density(0.0)


@pytest.mark.parametrize("mu,expected", [
    (0.6, lambda s, c: 5.0 / 7.0 * G * s),  # μ ≥ (2/7) tan θ: rolls without slip
    (0.05, lambda s, c: G * (s - 0.05 * c)),  # μ < (2/7) tan θ: slides
])
def test_sphere_on_an_inclined_wall(mu, expected):
    """A wall of arbitrary orientation: acceleration along a 25° incline from the closed forms."""
    theta = math.radians(25.0)
    n = np.array([-math.sin(theta), 0.0, math.cos(theta)])  # inward normal of the incline
    up_slope = np.array([math.cos(theta), 0.0, math.sin(theta)])  # unit tangent pointing up the slope
    r = 1e-3
    law = gl.ContactLaw(mu_r=0.0)
    kn = wall_stiffness(law.emod, law.kn_ks, r)[0]
    overlap = _mass(r) * G * math.cos(theta) / kn
    walls = gl.walls([[0, 0, 0]], [n], ["incline"], mu=mu, mu_r=0.0)
    x0 = (r - overlap) * n  # resting on the plane at its equilibrium overlap
    p = gl.spheres([x0], [r])
    sim = gl.Simulation(p, walls, law, damping=0.0, gravity=(0, 0, -G))
    sim.dt = sim.critical_timestep() / 10.0
    steps = 4000
    t = steps * sim.dt
    sim.run(steps)
    along = -float((p.pos[0] - x0) @ up_slope)  # distance travelled down the slope
    assert along == pytest.approx(0.5 * expected(math.sin(theta), math.cos(theta)) * t**2, rel=0.01)
    assert abs(float(p.pos[0] @ n) - (r - overlap)) < 1e-3 * overlap + 1e-12  # stays on the plane


def test_fixed_time_step_above_the_estimate_of_new_contacts_stops_the_run():
    r = 1e-3
    p = gl.spheres([[0, 0, 3 * r]], [r])
    floor = gl.walls([[0, 0, 0]], [[0, 0, 1]], ["floor"])
    sim = gl.Simulation(p, floor, gravity=(0, 0, -G))
    sim.dt = sim.critical_timestep()  # the free-flight bound: one contact with an equal sphere
    with pytest.raises(gl.SimulationError, match=r"fixed time step dt = .* exceeds the critical estimate"):
        sim.run(100000)  # the wall contact (twice as stiff) enters the list before the sphere lands
    assert p.pos[0, 2] > r  # stopped before touching


def test_evaluate_forces_gives_the_forces_of_the_next_step_and_changes_no_state(confined_packing):
    import copy

    a = copy.deepcopy(confined_packing)
    a.particles.vel[:] = 0.0
    a.particles.omega[:] = 0.0
    a.contacts.fs[:] = 0.0  # a state read from a file: at rest, no history
    a.contacts.mom[:] = 0.0
    a.contacts.wfs[:] = 0.0
    a.contacts.wmom[:] = 0.0
    a.contacts.f[:] = 0.0
    b = copy.deepcopy(a)
    before = [x.copy() for x in (a.particles.pos, a.contacts.fs, a.contacts.wfs, a.contacts.mom)]
    steps = a.step_count
    a.evaluate_forces()
    for x, y in zip(before, (a.particles.pos, a.contacts.fs, a.contacts.wfs, a.contacts.mom)):
        np.testing.assert_array_equal(x, y)
    assert a.step_count == steps and np.abs(a.walls.force).max() > 0
    b.step()  # the step computes the same forces from the same state
    np.testing.assert_array_equal(a.contacts.f, b.contacts.f)
    np.testing.assert_array_equal(a.walls.force, b.walls.force)


def test_the_time_step_estimate_is_that_of_each_body_and_nan_stays_nan():
    """Per body, sqrt(m/k) and sqrt(I/k_r) with k the sum over its listed pairs and walls (Eqs. 3, 6, 7),
    against the formula written out here; a NaN mass must give a NaN estimate, not a finite one."""
    from grainlab.engine.integrator import body_timesteps

    r = np.array([1e-3, 1.5e-3])
    p = gl.spheres([[0, 0, 1.1e-3], [0, 0, 3.7e-3]], r)  # a pair 0.1 mm apart, body 0 0.1 mm above the floor
    sim = gl.Simulation(p, gl.walls([[0, 0, 0]], [[0, 0, 1]], ["floor"]))
    law = sim.law
    assert sim.contacts.n_pairs == 1 and sim.contacts.wp.tolist() == [0]
    kn, ks, kr, _ = pair_stiffness(law.emod, law.kn_ks, r[0], r[1])
    wkn, wks, wkr, _ = wall_stiffness(law.emod, law.kn_ks, r[0])
    kt = np.array([max(kn, ks) + max(wkn, wks), max(kn, ks)])
    krot = np.array([ks * r[0] ** 2 + kr + wks * r[0] ** 2 + wkr, ks * r[1] ** 2 + kr])
    want = np.minimum(np.sqrt(p.mass / kt), np.sqrt(p.inertia[:, 0] / krot))
    np.testing.assert_allclose(body_timesteps(p, sim.contacts, law), want, rtol=1e-14)
    p.mass[1] = math.nan
    got = body_timesteps(p, sim.contacts, law)
    assert math.isnan(got[1]) and math.isfinite(got[0])
