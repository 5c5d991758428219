"""The DM04 reference curves that ship with grainlab (grainlab.studies.reference) and the checks that use them."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from grainlab.experiments import report
from grainlab.studies import paper, paper_figures, reference

ROOT = Path(__file__).resolve().parents[1]


def _driver():
    spec = importlib.util.spec_from_file_location("dm04_toyoura", ROOT / "benchmarks" / "reference" / "dm04_toyoura.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_paper_test_has_a_curve_with_its_provenance():
    """One file per test of Figs. 17, 18 and 20, each a lab file headed by what it is, with the paper's signs."""
    curves = reference.summary()["curves"]
    wanted = [reference.name("drained-compression", e0, p0 / 1e3) for e0, p0 in paper_figures.VALIDATION]
    wanted += [reference.name(f"undrained-{path}", e0, 400.0) for e0 in paper_figures.UNDRAINED_E0
               for path in ("compression", "extension")]
    assert sorted(curves) == sorted(wanted)
    for name, entry in curves.items():
        path = reference.DIR / name
        text = path.read_text()
        assert text.startswith("# A MODEL curve, not a measurement") and "Dafalias-Manzari (2004)" in text
        lab = report.read_lab(path)
        drained = entry["path"].startswith("drained")
        assert ("p_kPa" in lab) is not drained
        sign = -1.0 if entry["path"].endswith("extension") else 1.0
        target = 0.20 if drained else 0.15
        # each curve reaches its test's strain (the driver stops where the model stops converging)
        assert sign * lab["axial_strain"].min() >= -1e-12 and abs(lab["axial_strain"]).max() == pytest.approx(target)
        assert np.all(sign * lab["q_kPa"] >= -1e-9)  # q = σa − σr < 0 in extension
        if not drained:  # constant volume, from p0
            assert np.abs(lab["volumetric_strain"]).max() < 1e-12 and lab["p_kPa"][0] == pytest.approx(400.0)
        # the summary is the file's: the file keeps every 20th row (0.02 % of strain), flat near a peak
        k = int(np.argmax(np.abs(lab["q_kPa"])))
        assert lab["q_kPa"][k] == pytest.approx(entry["peak_q_kPa"], rel=2e-3)
        if drained:
            assert lab["volumetric_strain"][-1] == pytest.approx(entry["volumetric_strain_20"], rel=1e-5)  # 6 digits
        else:
            assert lab["p_kPa"].min() == pytest.approx(entry["p_min_kPa"], rel=2e-3)
            assert lab["q_kPa"][-1] == pytest.approx(entry["q_15_kPa"], rel=1e-5)


def test_the_calibration_curve_is_the_published_model():
    """The driver against the DM04 values quoted in issue 9 (e0 0.668, σ3 400 kPa; given to 2-3 digits):
    peak q 1 190 kPa at 4.3 %, φ′ 36.7°, εv −8 % at 20 %."""
    e = reference.find("drained-compression", 0.668, 400e3)
    assert e["peak_q_kPa"] == pytest.approx(1190.0, rel=0.01)
    assert e["peak_axial_strain"] == pytest.approx(0.043, abs=0.001)
    assert e["peak_friction_angle_deg"] == pytest.approx(36.7, abs=0.1)
    assert e["volumetric_strain_20"] == pytest.approx(-0.08, abs=0.0025)


def test_the_curves_are_converged_and_agree_with_opensees():
    """Five times finer steps move no graded value by more than 0.1 % (measured: 0.042 %; εv by 1e-4);
    OpenSees' own
    implementation of the model, where the summary has it (every compression test), differs by at most
    2.5 % in peak q, q at 15 % and the smallest p′, and by 1e-3 in εv at 20 %. Measured: 0.23-0.43 % on
    the drained peaks, 0.67-0.98 % on q at 15 %, 0.44-2.31 % on the smallest p′ (growing with e0), 7.6e-4 on εv;
    the difference between OpenSees' 3D integration and the triaxial form was not traced further."""
    checked = 0
    for name, entry in reference.summary()["curves"].items():
        study = entry["step_study"]
        for key, (coarse, fine) in study.items():
            if key == "steps":
                continue
            assert coarse == pytest.approx(fine, rel=1e-3, abs=1e-4 if key == "volumetric_strain_20" else 0), name
        if "opensees" in entry:
            o = entry["opensees"]
            assert all(abs(v) <= 0.025 for v in o["relative_difference"].values()), (name, o)
            assert abs(o["peak_q_kPa"][0] - o["peak_q_kPa"][1]) <= 0.025 * o["peak_q_kPa"][1], name
            assert abs(o.get("volumetric_strain_20_difference", 0.0)) <= 1e-3, name
            checked += 1
        if "opensees_extension_1_percent" in entry:  # the element is still axially symmetric at 1 %
            x = entry["opensees_extension_1_percent"]["relative_difference"]
            assert abs(x["q_kPa"]) <= 0.025 and abs(x["p_kPa"]) <= 0.025, name  # measured: at most 1.4 %
            checked += 1
    assert checked == 16  # the four drained and six undrained compressions, the six extensions to 1 %


def test_the_files_are_the_drivers_output():
    """The shipped curve is what the stress-point driver gives now (rows every 0.02 % of strain)."""
    drv = _driver()
    for path, e0, p0, sign, strain in (("undrained-extension", 0.849, 400e3, -1, 0.15),
                                       ("drained-compression", 0.750, 400e3, 1, 0.20)):
        rows = drv._curve(e0, p0 / 1e3, path.startswith("drained"), sign, strain)[::20]
        lab = report.read_lab(reference.find(path, e0, p0)["file"])
        assert len(rows) == len(lab["axial_strain"])
        np.testing.assert_allclose(rows[:, 2], lab["q_kPa"], rtol=1e-5, atol=1e-3)  # the file keeps 6 digits
        np.testing.assert_allclose(rows[:, 1], lab["volumetric_strain"], rtol=1e-5, atol=1e-9)
        if "p_kPa" in lab:
            np.testing.assert_allclose(rows[:, 3], lab["p_kPa"], rtol=1e-5)


def test_bolton_angles_solve_bolton():
    """Each drained state's Bolton (1986) φ′ satisfies φ′ = φcv + 3 I_R with I_R = I_D (10 − ln p′) − 1 at
    the peak's own p′ (σ3 constant), I_D from e_max 0.977 and e_min 0.597; φcv from DM04's Mc (31.1°)."""
    s = reference.summary()
    phi_cv = s["bolton"]["phi_cv_deg"]
    assert phi_cv == pytest.approx(math.degrees(math.asin(3 * 1.25 / 7.25)), abs=1e-9)
    drained = [e for e in s["curves"].values() if e["path"] == "drained-compression"]
    assert len(drained) == 4
    for e in drained:
        phi = e["bolton_peak_friction_angle_deg"]
        sn = math.sin(math.radians(phi))
        p = e["p0_kPa"] * ((1 + sn) / (1 - sn) + 2) / 3
        i_d = (0.977 - e["e0"]) / (0.977 - 0.597)
        assert phi == pytest.approx(phi_cv + 3 * min(max(i_d * (10 - math.log(p)) - 1, 0.0), 4.0), abs=1e-6)
    again = _driver().bolton_peak_angle(0.668, 400.0, phi_cv)[0]
    assert again == pytest.approx(drained[0]["bolton_peak_friction_angle_deg"])


def _run(entry_name, scale=1.0, **cfg):
    """A Result whose history is a DM04 curve with q scaled by ``scale``."""
    entry = reference.summary()["curves"][entry_name]
    lab = reference.curves({**entry, "file": reference.DIR / entry_name})
    n = len(lab["axial_strain"])
    q = scale * lab["q_kPa"]
    p = lab["p_kPa"]
    h = {"axial_strain": lab["axial_strain"], "q_kPa": q, "volumetric_strain": lab["volumetric_strain"], "p_kPa": p,
         "friction_angle_deg": np.degrees(np.arcsin(np.abs(q) / (2 * p + q / 3))), "coordination": np.full(n, 5.0),
         "fabric_A": np.zeros(n)}
    config = {"porosity": entry["e0"] / (1 + entry["e0"]), "p0": entry["p0_kPa"] * 1e3, "path": entry["path"],
              "shapes": "spheres", "preset": "toyoura-spheres", **cfg}
    return paper_figures.Result(entry_name, config, {}, h)


def test_figures_grade_runs_against_their_reference():
    names = [reference.name("drained-compression", e0, p0 / 1e3) for e0, p0 in paper_figures.VALIDATION]
    check = paper_figures.FIGURES["fig18"].check
    same = check([_run(n) for n in names], False)
    assert same["verdict"] == "holds" and all(v["grade"] == "within 10 %" for v in same["against_dm04"].values())
    assert all(abs(v["volumetric_strain_20"]["error"]) < 1e-6 for v in same["against_dm04"].values())  # 6 digits
    off = check([_run(n, 1.15 if k == 2 else 1.0) for k, n in enumerate(names)], False)
    assert off["verdict"] == "does not hold"
    assert off["against_dm04"][names[2]]["grade"] == "within 20 %"
    # the reference peak is the summary's, the model's a file row's (6 digits, every 0.02 %)
    assert off["against_dm04"][names[2]]["peak_q_kPa"]["relative_error"] == pytest.approx(0.15, abs=2e-5)
    far = paper_figures.against_dm04(_run(names[0], 1.3))
    assert far["grade"] == "not within 20 %"
    cal = paper_figures.FIGURES["fig17"].check([_run(names[0], 1.05)], False)
    assert cal["verdict"] == "holds" and "toyoura-spheres" in cal["verdict_text"] and "DM04" in cal["verdict_text"]
    und = reference.name("undrained-compression", 0.849, 400.0)
    u = paper_figures.against_dm04(_run(und, 0.9))
    assert u["graded_on"] == "q_15_kPa" and u["q_15_kPa"]["relative_error"] == pytest.approx(-0.1, abs=2e-5)
    assert u["p_min_kPa"]["relative_error"] == pytest.approx(0.0, abs=2e-5)
    assert paper_figures.against_dm04(_run(und, porosity=0.40)) is None  # no curve at that e0
    # fig20 on DM04's own curves: DM04 is less contractive in extension, so the paper's statement fails
    pair = [_run(und), _run(reference.name("undrained-extension", 0.849, 400.0))]
    v = paper_figures.FIGURES["fig20"].check(pair, False)
    assert v["verdict"] == "does not hold"
    assert v["verdict_text"].endswith("against the DM04 curves (q at 15 %; a model, not the lab): 2 within 10 %")


def test_paper_preset_must_be_a_sphere_set():
    assert paper.sphere_preset(None) == "paper-spheres" and paper.sphere_preset("toyoura-spheres") == "toyoura-spheres"
    with pytest.raises(ValueError, match="--preset 'paper-polyhedra-set2': the figures take a sphere parameter set"):
        paper.sphere_preset("paper-polyhedra-set2")


def test_presets_keep_table_3_beside_the_calibrated_set():
    """paper-spheres is Table 3 exactly; toyoura-spheres changes only what the calibration fitted."""
    from grainlab.experiments.config import PRESETS

    table3 = {"emod": 450e6, "kn_ks": 3.0, "mu": 0.6, "mu_r": 0.38, "n": 7530, "psd": "toyoura"}
    assert PRESETS["paper-spheres"] == table3
    cal = PRESETS["toyoura-spheres"]
    assert {k: v for k, v in cal.items() if k not in ("emod", "mu", "mu_r")} == {
        k: v for k, v in table3.items() if k not in ("emod", "mu", "mu_r")}
    folder = ROOT / "benchmarks" / "results" / "toyoura-spheres" / "calibration-n2000"
    stored = json.loads((folder / "calibration.json").read_text())
    best = stored["best"]
    assert (cal["emod"], cal["mu"], cal["mu_r"]) == pytest.approx((best["emod"], best["mu"], best["mu_r"]), rel=5e-3)


def test_paper_figures_take_the_calibrated_preset_for_their_sphere_runs():
    plan = paper.planned(["fig17", "fig18", "fig20"], False, "toyoura-spheres")
    presets = {name: {c["preset"] for _, c in runs} for name, runs in plan.items()}
    assert presets == {"fig17": {"toyoura-spheres", "paper-polyhedra-set2"}, "fig18": {"toyoura-spheres"},
                       "fig20": {"toyoura-spheres"}}
    cal = next(c for _, c in plan["fig17"] if c["preset"] == "toyoura-spheres")
    from grainlab.experiments.config import PRESETS
    assert all(cal[k] == PRESETS["toyoura-spheres"][k] for k in ("emod", "mu", "mu_r"))
    # every sphere run of these figures has its DM04 curve
    for runs in plan.values():
        for label, c in runs:
            if c["shapes"] == "spheres":
                assert paper_figures.dm04(paper_figures.Result(label, c, {}, None)) is not None, label


def test_peak_friction_angle_in_compression_and_extension_and_above_the_floor():
    """sin φ′ = |q| / (2p′ + q/3): σ1/σ3 = 3 gives 30° in compression (q = 2σ3) and in extension
    (q = −2σa, σr = 3σa); rows at p′ ≤ the floor (a liquefied sample) are left out."""
    s3 = 100.0
    assert report.peak_friction_angle([2 * s3], [s3 + 2 * s3 / 3]) == pytest.approx(30.0, abs=1e-12)
    sa = 100.0  # extension: σr = 3σa, q = σa − σr = −2σa, p = (σa + 2σr)/3
    assert report.peak_friction_angle([-2 * sa], [(sa + 6 * sa) / 3]) == pytest.approx(30.0, abs=1e-12)
    q, p = [0.0, 2 * s3, 1.0], [s3, s3 + 2 * s3 / 3, 0.5]  # the last row: q/p′ of two vanishing stresses
    assert report.peak_friction_angle(q, p, floor=10.0) == pytest.approx(30.0, abs=1e-12)
    assert report.peak_friction_angle(q, p) > 30.0
    assert report.peak_friction_angle(q, p, floor=1e3) is None


def test_a_sample_that_relaxes_past_its_porosity_is_said_so():
    """The preparation holds the porosity with the test's friction; consolidated once more with the
    loading's settings, a loose sample can still settle at p0 (before grainlab 0.11 the preparation tuned
    the compaction's porosity only, and toyoura-spheres asked e0 0.880 started at 0.852, docs/fidelity.md
    section 6). The run says so in summary.json and on stderr."""
    from grainlab.experiments import config
    from grainlab.experiments.driver import porosity_warning

    cfg = config.complete({"preset": "toyoura-spheres", "porosity": 0.468085})
    assert porosity_warning(cfg, {"porosity": 0.4675, "local_porosity": 0.40}) is None  # within ±0.002
    text = porosity_warning(cfg, {"porosity": 0.4599, "local_porosity": 0.40})
    assert text.startswith("porosity = 0.468085 ± 0.002 was reached in the preparation with the test's friction")
    assert "mu 0.378, mu_r 0.234" in text and "to 0.4599 (e0 0.852)" in text
    local = config.complete({**cfg, "porosity_measure": "local"})
    assert porosity_warning(local, {"porosity": 0.40, "local_porosity": 0.4675}) is None  # the measure asked


@pytest.mark.parametrize("spec", sorted((ROOT / "benchmarks" / "toyoura").glob("*.toml")), ids=lambda p: p.name)
def test_the_shipped_validation_specs_expand_to_their_lab_curves(spec, tmp_path):
    """Each spec of benchmarks/toyoura expands (configs valid, lab files found and read): every run names
    a DM04 curve of its own path and state, and no two runs are the same."""
    from grainlab.studies import sweep

    jobs = sweep.expand(sweep.read_spec(spec), tmp_path)
    assert jobs and len({j.id for j in jobs}) == len(jobs)
    for j in jobs:
        name = Path(j.lab).name
        e0 = j.config["porosity"] / (1.0 - j.config["porosity"])
        assert name == f"dm04-{j.config['path']}-e{e0:.3f}-p{j.config['p0'] / 1e3:g}.csv", (name, j.label)
