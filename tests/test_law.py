"""The contact law of Section 2.2 checked on single contacts with prescribed kinematics."""

import math

import numpy as np
import pytest

from grainlab.engine import interaction
from grainlab.engine.law import ContactLaw, linear_rolling, pair_stiffness, wall_stiffness

EMOD, RATIO = 450e6, 3.0


def test_stiffness_formulas_eqs_3_6_7():
    r1, r2 = 1.0e-3, 1.6e-3
    kn, ks, kr, rm = pair_stiffness(EMOD, RATIO, r1, r2)
    assert kn == pytest.approx(EMOD * math.pi * r1**2 / (r1 + r2), rel=1e-15)
    assert ks == pytest.approx(kn / RATIO, rel=1e-15)
    assert rm == pytest.approx(1.0 / (1.0 / r1 + 1.0 / r2), rel=1e-15)
    assert kr == pytest.approx(ks * rm**2, rel=1e-15)
    # symmetric in the two radii
    assert pair_stiffness(EMOD, RATIO, r2, r1) == pytest.approx((kn, ks, kr, rm), rel=1e-15)
    # walls: deformable length R (PFC), i.e. twice the equal-sphere stiffness (mirror image)
    knw, ksw, krw, rmw = wall_stiffness(EMOD, RATIO, r1)
    assert knw == pytest.approx(2.0 * pair_stiffness(EMOD, RATIO, r1, r1)[0], rel=1e-15)
    assert rmw == r1 and krw == pytest.approx(ksw * r1**2, rel=1e-15)


def _law(kn, ks, kr, rm, mu, mu_r, overlap, n, dv, dw, spin, dt, fs, m):
    out = linear_rolling(kn, ks, kr, rm, mu, mu_r, overlap, *n, *dv, *dw, spin, dt, *fs, *m)
    return out[0:3], out[3:6], out[6:9]


def test_small_bend_rotation_gives_kr_theta():
    kn, ks, kr, rm = pair_stiffness(EMOD, RATIO, 1e-3, 1e-3)
    overlap = 1e-6
    theta = 1e-7  # below the cap: μr fn Rm / Kr = 0.38 * 0.707 * 5e-4 / 39 ≈ 3.4e-6 rad
    assert kr * theta < 0.38 * kn * overlap * rm
    dt = 1e-7
    _, _, m = _law(kn, ks, kr, rm, 0.6, 0.38, overlap, (0, 0, 1.0), (0, 0, 0), (theta / dt, 0, 0), 0.0, dt,
                   (0, 0, 0), (0, 0, 0))
    assert m == pytest.approx((kr * theta, 0.0, 0.0), rel=1e-12)


def test_pure_twist_gives_no_rolling_moment_eq9():
    kn, ks, kr, rm = pair_stiffness(EMOD, RATIO, 1e-3, 1.3e-3)
    n = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    _, _, m = _law(kn, ks, kr, rm, 0.6, 0.38, 1e-6, n, (0, 0, 0), 3.0 * n, 0.0, 1e-7, (0, 0, 0), (0, 0, 0))
    bend_equivalent = kr * 3.0 * 1e-7  # the moment the same rate would give as a bend
    assert np.linalg.norm(m) < 1e-12 * bend_equivalent  # round-off only


def test_rolling_moment_and_shear_force_never_exceed_their_caps():
    rng = np.random.default_rng(3)
    kn, ks, kr, rm = pair_stiffness(EMOD, RATIO, 1e-3, 1.5e-3)
    mu, mu_r = 0.6, 0.38
    fs = np.zeros(3)
    m = np.zeros(3)
    n = np.array([0.0, 0.0, 1.0])
    peak_m = peak_f = 0.0
    for _ in range(2000):
        overlap = rng.uniform(0.0, 2e-6)
        f, fs, m = _law(kn, ks, kr, rm, mu, mu_r, overlap, n, rng.normal(0, 1e-3, 3), rng.normal(0, 5.0, 3), 0.0,
                        1e-6, fs, m)
        fn = kn * overlap
        ratio_m = np.linalg.norm(m) / (mu_r * fn * rm)
        ratio_f = np.linalg.norm(fs) / (mu * fn)
        assert ratio_m <= 1.0 + 1e-12 and ratio_f <= 1.0 + 1e-12
        peak_m, peak_f = max(peak_m, ratio_m), max(peak_f, ratio_f)
        assert abs(np.dot(fs, n)) < 1e-12 * (np.linalg.norm(fs) + 1e-300)
    # the sequence is violent enough to reach both caps, so the bounds were exercised
    assert peak_m == pytest.approx(1.0, rel=1e-9) and peak_f == pytest.approx(1.0, rel=1e-9)


def test_shear_increment_eq4_and_normal_force_eq2():
    kn, ks, kr, rm = pair_stiffness(EMOD, RATIO, 1e-3, 1e-3)
    dt = 1e-7
    f, fs, _ = _law(kn, ks, kr, rm, 0.6, 0.0, 2e-6, (0, 0, 1.0), (1e-3, 0, 5e-3), (0, 0, 0), 0.0, dt,
                    (0, 0, 0), (0, 0, 0))
    assert fs == pytest.approx((ks * 1e-3 * dt, 0.0, 0.0), rel=1e-12)  # normal part of dv removed
    assert f[2] == pytest.approx(-kn * 2e-6, rel=1e-12)  # repulsion pushes body 1 away from body 2


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize("axis", [(0, 0, 1.0), (1.0, 0, 0), (1.0, 1.0, 0.3)])
def test_objectivity_rigid_rotation_keeps_fs_and_m(axis):
    """A loaded pair turned as a rigid body keeps |fs| and |M|, and both turn with it."""
    r = np.array([1e-3, 1.4e-3])
    pos = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.4e-3 - 2e-6]])
    rate = 50.0  # rad/s about `axis` through the origin
    dt = 1e-6
    w = rate * np.asarray(axis, float) / np.linalg.norm(axis)
    fs = np.array([[2e-3, -1e-3, 0.0]])
    mom = np.array([[1e-7, 2e-7, 0.0]])
    f, tj = np.zeros((1, 3)), np.zeros((1, 3))
    force, torque = np.zeros((2, 3)), np.zeros((2, 3))
    pi, pj, row_start = np.array([0], np.int32), np.array([1], np.int32), np.array([0, 1, 1])
    no_walls = (np.zeros(3, np.int64), np.zeros(0, np.int32), np.zeros(0, np.int32)) + (np.zeros((0, 3)),) * 4 + (np.zeros(0),) \
        + (np.zeros((0, 3)),) * 3 + (np.zeros(0),) * 2
    omega = np.tile(w, (2, 1))
    scratch = np.zeros((1, interaction.SLOTS * interaction.BLOCK))
    fs0, m0 = np.linalg.norm(fs), np.linalg.norm(mom)
    steps = 2000  # 0.1 rad in total
    for k in range(steps):
        rot = _rotation(axis, rate * dt * k)
        x = pos @ rot.T
        vel = np.cross(w, x)
        interaction.sphere_forces(x, vel, omega, r, np.ones(2), np.zeros(3), pi, pj, row_start, fs, mom, f, tj,
                                  *no_walls, EMOD, RATIO, 10.0, 10.0, dt, 0.5, force, torque, scratch)
    assert np.linalg.norm(fs) == pytest.approx(fs0, rel=1e-10)  # rounding of v = ω × x only
    assert np.linalg.norm(mom) == pytest.approx(m0, rel=1e-10)
    # direction: turned by the same rotation, to first order in the step angle (0.1 rad in 2000 steps)
    rot = _rotation(axis, rate * dt * (steps - 1))
    np.testing.assert_allclose(fs[0], rot @ np.array([2e-3, -1e-3, 0.0]), atol=1e-4 * fs0)
    np.testing.assert_allclose(mom[0], rot @ np.array([1e-7, 2e-7, 0.0]), atol=1e-4 * m0)


def test_contact_law_parameters_validated():
    for kw, field in [({"emod": 0.0}, "emod"), ({"emod": float("nan")}, "emod"), ({"kn_ks": 0.0}, "kn_ks"),
                      ({"kn_ks": -1.0}, "kn_ks"), ({"mu": -0.1}, "mu"), ({"mu_r": -1e-3}, "mu_r"),
                      ({"emod": float("inf")}, "emod")]:
        with pytest.raises(ValueError, match=rf"^{field} = .*must be"):
            ContactLaw(**kw)
