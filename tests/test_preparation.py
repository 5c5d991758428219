"""Sample preparation (method 1 of Section 2.4) and sample files."""

import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure
from grainlab.lab import packing, preparation
from grainlab.io import results

LAW = gl.ContactLaw(emod=450e6, kn_ks=3.0, mu=0.6, mu_r=0.38)


@pytest.fixture(scope="module")
def prepared():
    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(0))
    return preparation.prepare_isotropic(radius, 0.455, 100e3, LAW, seed=2)


def test_friction_tuning_hits_the_target_porosity(prepared):
    sim, prep = prepared
    n = measure.porosity(sim.particles, measure.box_volume(sim.walls))
    assert n == pytest.approx(0.455, abs=0.002)
    assert len(prep.tries) >= 2 and 0.0 <= prep.mu_compaction <= 1.0
    assert sim.law == LAW  # the test friction is restored
    np.testing.assert_allclose(measure.box_stress(sim.walls), 100e3, rtol=0.01)
    assert measure.unbalanced_force(sim) < 0.01


@pytest.mark.parametrize("target,match", [(0.30, "too dense"), (0.70, "too loose")])
def test_unreachable_porosity(target, match):
    radius = packing.uniform_radii(200, 1e-3, 1.7, np.random.default_rng(0))
    with pytest.raises(ValueError, match=rf"porosity = {target:g}: {match} for these spheres"):
        preparation.prepare_isotropic(radius, target, 100e3, LAW, seed=2)


def test_scaling_to_the_paper_box_keeps_stress_and_porosity(prepared):
    import copy

    sim = copy.deepcopy(prepared[0])
    n0 = measure.porosity(sim.particles, measure.box_volume(sim.walls))
    s0 = measure.box_stress(sim.walls)
    lw0 = np.diag(measure.love_weber_stress(sim, measure.box_volume(sim.walls)))
    factor = preparation.scale_to_box(sim)
    assert measure.box_volume(sim.walls) == pytest.approx(0.2 * 0.2 * 0.3, rel=1e-12)
    assert factor > 1
    # consistent at once, before any step: wall and Love-Weber stresses unchanged
    np.testing.assert_allclose(measure.box_stress(sim.walls), s0, rtol=1e-12)
    np.testing.assert_allclose(np.diag(measure.love_weber_stress(sim, measure.box_volume(sim.walls))), lw0, rtol=1e-12)
    sim.step()
    assert measure.porosity(sim.particles, measure.box_volume(sim.walls)) == pytest.approx(n0, abs=1e-9)
    np.testing.assert_allclose(measure.box_stress(sim.walls), s0, rtol=1e-3)  # Eq. 3: size-independent


def test_sample_file_round_trip_and_corruption(prepared, tmp_path):
    sim = prepared[0]
    path = tmp_path / "s.npz"
    results.save_sample(path, preparation.sample_arrays(sim), {"porosity": 0.44})
    arrays, meta = results.load_sample(path)
    assert meta == {"porosity": 0.44}
    np.testing.assert_array_equal(arrays["pos"], sim.particles.pos)
    again = preparation.sample_simulation(arrays, LAW)
    np.testing.assert_array_equal(again.particles.radius, sim.particles.radius)
    np.testing.assert_allclose(again.particles.mass, sim.particles.mass, rtol=1e-14)
    np.testing.assert_array_equal(again.walls.point, sim.walls.point)
    blob = bytearray(path.read_bytes())
    (tmp_path / "truncated.npz").write_bytes(bytes(blob[: len(blob) // 2]))
    with pytest.raises(ValueError, match=r"truncated.npz': not a readable grainlab sample"):
        results.load_sample(tmp_path / "truncated.npz")
    (tmp_path / "foreign.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(ValueError, match="not a readable grainlab sample"):
        results.load_sample(tmp_path / "foreign.npz")
    np.savez(tmp_path / "other.npz", header=np.array("{}"), pos=np.zeros(3), radius=np.zeros(1), density=np.zeros(1),
             wall_point=np.zeros(1), wall_normal=np.zeros(1))
    with pytest.raises(ValueError, match="format tag missing"):
        results.load_sample(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="no such file"):
        results.load_sample(tmp_path / "missing.npz")


def test_sample_checksum_detects_altered_arrays(prepared, tmp_path):
    sim = prepared[0]
    path = tmp_path / "s.npz"
    results.save_sample(path, preparation.sample_arrays(sim), {})
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data["radius"] = data["radius"] * 1.01
    np.savez(path, **data)
    with pytest.raises(ValueError, match="checksum mismatch"):
        results.load_sample(path)


def test_atomic_writers_leave_no_partial_file(tmp_path):
    results.write_json(tmp_path / "summary.json", {"a": np.float64(1.5), "b": float("nan"), "status": "complete"})
    assert (tmp_path / "summary.json").read_text().count('"b": null') == 1
    results.write_csv(tmp_path / "h.csv", ["x", "y"], [(1.0, float("nan")), (2.0, 3.0)])
    assert (tmp_path / "h.csv").read_text().splitlines() == ["x,y", "1.0,", "2.0,3.0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.csv", "summary.json"]  # no temporary left


@pytest.mark.slow  # 30 s; test_experiments' deposition from the CLI checks the CLI's way to it in the default run
def test_gravity_deposition_hits_the_target_porosity():
    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(4))
    sim, prep = preparation.prepare_deposition(radius, 0.47, 100e3, LAW, seed=1)
    assert measure.porosity(sim.particles, measure.box_volume(sim.walls)) == pytest.approx(0.47, abs=0.002)
    np.testing.assert_allclose(measure.box_stress(sim.walls), 100e3, rtol=0.01)
    assert sim.law == LAW and np.all(sim.gravity == 0.0)
    assert len(prep.tries) >= 1


def test_the_deposition_cloud_settles_into_a_column_as_slender_as_the_spheres():
    """Spheres keep grainlab 0.5's cloud exactly (a box 2 × 2 × 6 at a bounding-sphere fraction of 0.25). The
    Toyoura polyhedra of Set 2 fill about a third of their bounding spheres: in that box their column
    settled at 0.27 of its width (measured, N = 300: a slab, not a triaxial sample). Their cloud is as
    wide as a sphere cloud of their own volume, so that the column, at the solid fraction a deposition
    reaches (0.56–0.6), is 1.2–1.9 times as tall as wide as for spheres (measured, N = 300: 1.37 after p0)."""
    from grainlab.experiments import config
    from grainlab.experiments.inputs import grains_of

    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(0))
    parts, lo, hi, height = preparation._deposition_cloud(radius, 3)
    old, lo0, hi0 = packing.random_cloud(radius, aspect=(2.0, 2.0, 6.0), solid_fraction=0.25, seed=3)
    np.testing.assert_array_equal(parts.pos, old.pos)
    np.testing.assert_array_equal(hi, hi0)
    assert height == 0.3 * (hi0[2] - lo0[2])
    grains = grains_of(config.complete({"preset": "paper-polyhedra-set2", "n": 300, "porosity": 0.41, "p0": 200e3}))
    parts, lo, hi, height = preparation._deposition_cloud(grains, 3)
    w = hi[0] - lo[0]
    solid = float(parts.volume().sum())
    for fraction in (0.56, 0.6):
        assert 1.2 < solid / (fraction * w**3) < 1.9
    # every bounding sphere inside the cloud's box (parts.radius: the bounding radii, in the cloud's order)
    assert np.all(parts.pos - parts.radius[:, None] >= lo) and np.all(parts.pos + parts.radius[:, None] <= hi)
    assert height == pytest.approx(0.9 * w, rel=1e-12)


def test_loose_targets_use_rolling_friction_during_compaction():
    """Beyond what friction alone gives (n = 0.473 here at μ = 1), μr is raised as well (Section 2.4)."""
    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(0))
    sim, prep = preparation.prepare_isotropic(radius, 0.50, 100e3, LAW, seed=2)
    assert measure.porosity(sim.particles, measure.box_volume(sim.walls)) == pytest.approx(0.50, abs=0.002)
    assert prep.mu_compaction == 1.0 and 0.0 < prep.mu_r_compaction <= 0.5
    assert sim.law == LAW


def test_scaled_sample_follows_the_same_motion_in_scaled_lengths_and_times(prepared):
    """Eq. 3 makes the size scaling transparent: masses ∝ s³, stiffnesses ∝ s, so times ∝ s, velocities
    unchanged, angular velocities ∝ 1/s. A moving sample and its scaled copy, stepped the same number of
    steps, must stay images of each other (grainlab 0.1 multiplied velocities by s: a shaken start)."""
    import copy

    a = copy.deepcopy(prepared[0])
    rng = np.random.default_rng(3)
    a.particles.vel[:] = rng.normal(0.0, 1e-3, a.particles.vel.shape)
    a.particles.omega[:] = rng.normal(0.0, 1e-3, a.particles.omega.shape) / a.particles.radius[:, None]
    b = copy.deepcopy(a)
    s = preparation.scale_to_box(b)
    assert s > 5
    assert b.dt == pytest.approx(s * a.dt, rel=1e-12)
    ratio = measure.kinetic_energy(a.particles) / measure.elastic_energy(a)
    assert measure.kinetic_energy(b.particles) / measure.elastic_energy(b) == pytest.approx(ratio, rel=1e-9)
    np.testing.assert_array_equal(b.particles.vel, a.particles.vel)
    np.testing.assert_allclose(b.particles.omega * s, a.particles.omega, rtol=1e-14)
    a.run(300)
    b.run(300)
    # rounding only (~1e-9 relative after 300 steps of a jammed packing); the old bug moved bodies
    # (s − 1)·v·t ≈ 1e-6 m farther
    np.testing.assert_allclose(b.particles.pos / s, a.particles.pos, rtol=0, atol=1e-10)


def test_tuning_can_target_the_local_porosity_of_the_measurement_sphere():
    """Reading of Section 2.4 where the target porosity is n_c (Eq. 15): the tuning hits n_c, and the box
    porosity n_b, which includes the looser layers along the walls, comes out higher. Tolerance: the
    measurement sphere of a 300-grain box holds few grains, and n_c is not monotonic in μ at this size:
    tries at μ from 0.407 to 0.419 gave n_c from 0.409 to 0.431 (a CI run), so a tolerance of 0.002 tests
    the luck of the draw; 0.005 is inside that scatter and far below the gap to n_b (0.047 here)."""
    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(0))
    sim, prep = preparation.prepare_isotropic(radius, 0.42, 100e3, LAW, seed=2, target_measure="local", tol=0.005)
    assert measure.local_porosity(sim) == pytest.approx(0.42, abs=0.005)
    assert measure.porosity(sim.particles, measure.box_volume(sim.walls)) > 0.43
    with pytest.raises(ValueError, match="porosity_measure = 'box': must be one of global, local"):
        preparation.prepare_isotropic(radius, 0.42, 100e3, LAW, target_measure="box")


def test_a_tuning_that_fails_on_noise_says_so():
    """n(μ) of a small sample is noisy: the largest fall of n as the friction grows is reported, so that the
    user knows a tolerance below it cannot be met by tuning μ."""
    assert preparation.noise_fall({0.0: 0.40, 0.5: 0.41, 1.0: 0.42}) == 0.0
    assert preparation.noise_fall({0.0: 0.40, 0.4: 0.431, 0.45: 0.409, 0.5: 0.425}) == pytest.approx(0.022)
    assert preparation.noise_fall({1.0: 0.45, 0.0: 0.40}) == 0.0  # taken in the order of the knob, not of the tries


def test_compaction_by_the_walls_keeps_the_sizes_and_reaches_p0():
    """Section 2.4's other reading: the walls move in on the contact-free cloud; no radius grows."""
    radius = packing.uniform_radii(300, 1e-3, 1.7, np.random.default_rng(0))
    parts, lo, hi = packing.lattice_cloud(radius, aspect=(2.0, 2.0, 3.0), rng=np.random.default_rng(1))
    before = np.sort(parts.radius.copy())
    sim = packing.compact(parts, lo, hi, gl.ContactLaw(mu=0.1, mu_r=0.0), 100e3, by="walls")
    np.testing.assert_array_equal(np.sort(sim.particles.radius), before)
    np.testing.assert_allclose(measure.box_stress(sim.walls), 100e3, rtol=0.01)
    assert measure.unbalanced_force(sim) < 0.01
    assert np.all(measure.box_extent(sim.walls) < 0.9 * (hi - lo))  # the walls moved in
    with pytest.raises(ValueError, match="compaction = 'shake': must be one of growth, walls"):
        packing.compact(parts, lo, hi, LAW, 100e3, by="shake")


def _tuned(monkeypatch, n_of_mu, long_tries, target=0.4016):
    """The tries of preparation._tune on a stand-in preparation whose settled porosity is n_of_mu(μ)."""
    from types import SimpleNamespace

    monkeypatch.setitem(preparation.POROSITY_MEASURES, "global", lambda sim: sim.n)
    monkeypatch.setattr(packing, "equilibrate", lambda *a: 0)
    law = gl.ContactLaw(emod=200e6, kn_ks=3.0, mu=0.6, mu_r=0.0)
    _, prep = preparation._tune(lambda mu, mu_r: SimpleNamespace(n=n_of_mu(mu), step_count=100, law=None), target,
                                200e3, law, 0.002, 1.0, 0.0, 12, 0.01, 0.01, "deposition", long_tries=long_tries)
    return [round(t[0], 4) for t in prep.tries]


def test_the_deposition_tuning_interpolates_in_ln_mu(monkeypatch):
    """Set 2's four depositions at N = 1 000 with 0.6's tuning (docs/polyhedra.md): μ 0.1, 0.1201, 0.139,
    0.2 settled at n_b 0.3926, 0.4006, 0.4095, 0.4246: slopes 0.044, 0.061, 0.042 per unit of ln μ between
    neighbours, against 0.40, 0.47, 0.25 per unit of μ. Through those points (interpolated in ln μ), the
    deposition's tuning (long tries) needs three tries: 0.1, 0.2, then 0.1·2^0.281 = 0.1215 at n_b 0.4013.
    The compaction's keeps grainlab 0.6's rule, written out here: regula falsi in μ pulled halfway to the
    midpoint, from [0.1, 1.0]."""
    pts = np.array([[0.1, 0.3926], [0.1201, 0.4006], [0.139, 0.4095], [0.2, 0.4246], [1.0, 0.47]])
    n_of_mu = lambda mu: float(np.interp(np.log(mu), np.log(pts[:, 0]), pts[:, 1]))  # noqa: E731
    assert _tuned(monkeypatch, n_of_mu, True) == [0.1, 0.2, 0.1215]
    lo, hi, want = 0.1, 1.0, [0.1, 1.0]
    while abs(n_of_mu(want[-1]) - 0.4016) > 0.002:
        frac = min(max((0.4016 - n_of_mu(lo)) / (n_of_mu(hi) - n_of_mu(lo)), 0.0), 1.0)
        mid = lo + (hi - lo) * 0.5 * (frac + 0.5)
        lo, hi = (mid, hi) if n_of_mu(mid) < 0.4016 else (lo, mid)
        want.append(mid)
    assert len(want) > 3 and _tuned(monkeypatch, n_of_mu, False) == [round(m, 4) for m in want]


def _settling_tuning(monkeypatch, target, store=None, calls=None):
    """preparation._tune on a stand-in whose compaction porosity is 0.40 + 0.07 t on the knob t (μ = t up to 1,
    then μr = 0.5 (t - 1)), and whose packing, once the test's friction is restored, loses half of what it
    has above 0.44: n = 0.44 + (n_c - 0.44) / 2 (a loose packing made with much friction settles).
    ``calls`` counts the compactions made and the re-equilibrations."""
    from types import SimpleNamespace

    calls = {} if calls is None else calls

    def settle(sim, *args):
        calls["restores"] = calls.get("restores", 0) + 1
        sim.n = min(sim.n, 0.44 + (sim.n - 0.44) / 2.0)
        return 50

    def make(mu, mu_r):
        calls["compactions"] = calls.get("compactions", 0) + 1
        return SimpleNamespace(n=0.40 + 0.07 * (mu + 2.0 * mu_r), step_count=100, law=None)

    monkeypatch.setitem(preparation.POROSITY_MEASURES, "global", lambda sim: sim.n)
    monkeypatch.setattr(packing, "equilibrate", settle)
    law = gl.ContactLaw(emod=200e6, kn_ks=3.0, mu=0.3, mu_r=0.0)
    return preparation._tune(make, target, 200e3, law, 0.002, 1.0, 0.5, 12, 0.01, 0.01, "compaction", store)


def test_the_tuning_holds_the_porosity_once_the_test_friction_is_restored(monkeypatch):
    """Section 2.4 tunes the compaction friction to reach the test's initial porosity. The stand-in's packing
    at n_c = 0.46 settles to 0.45 with the test's friction, so the first search (on n_c) misses, and the second
    (on the settled n) must find n_c = 0.48 (t = 8/7: μ = 1, μr = 1/14), where the packing settles to 0.46;
    a target beyond what the loosest compaction (n_c 0.54) settles to (0.49) is refused, with that limit."""
    sim, prep = _settling_tuning(monkeypatch, 0.46)
    assert sim.n == pytest.approx(0.46, abs=0.002) and sim.law.mu == 0.3  # the restored sample, at the target
    assert prep.settled[0][2] == pytest.approx(0.45, abs=0.001)  # phase 1's pick (n_c 0.46 ± 0.002), settled
    assert len(prep.settled) >= 2 and prep.settled[-1][2] == pytest.approx(0.46, abs=0.002)  # phase 2's pick
    assert prep.mu_compaction == 1.0 and prep.mu_r_compaction == pytest.approx(1 / 14, abs=0.002 / 0.07)
    assert prep.steps == sum(t[3] for t in prep.tries) + 50 * len(prep.settled)
    sim, prep = _settling_tuning(monkeypatch, 0.43)  # dense: nothing settles, one restore
    assert sim.n == pytest.approx(0.43, abs=0.002) and len(prep.settled) == 1
    with pytest.raises(ValueError, match=r"porosity = 0.5: too loose for these spheres with their test friction "
                                         r"\(mu 0.3, mu_r 0\) at p0 = 200000 Pa; compaction with friction 1 and "
                                         r"rolling friction 0.5 gives 0.5400 and settles to 0.4900 \(e0 0.961\) "
                                         r"once the test's friction is restored, allowed range \[\.\.\., 0.4920\]"):
        _settling_tuning(monkeypatch, 0.50)


def test_a_second_attempt_replays_both_searches(monkeypatch, tmp_path):
    """The tuning store (experiments.checkpoint.TuningStore, its file writes left out) keeps each try's
    settled porosity and the compaction state of the best: a second attempt redoes no compaction and
    re-equilibrates once, the final pick, to the same sample and the same record."""
    from grainlab.experiments import checkpoint

    monkeypatch.setattr(checkpoint, "snapshot", lambda sim, driver: ({}, driver))
    monkeypatch.setattr(checkpoint.results, "save_npz", lambda *args, **kw: None)
    store = checkpoint.TuningStore(tmp_path / "t.npz", {"k": 1})
    sim1, prep1 = _settling_tuning(monkeypatch, 0.46, store)
    assert store.best[1].n > 0.47  # the compaction (n_c 0.48 ± 0.004) kept, not the restored sample (0.46)
    calls = {}
    sim2, prep2 = _settling_tuning(monkeypatch, 0.46, store, calls)
    assert calls == {"restores": 1} and store.replayed == len(prep1.tries)
    assert (sim2.n, prep2.tries, prep2.settled, prep2.steps) == (sim1.n, prep1.tries, prep1.settled, prep1.steps)
