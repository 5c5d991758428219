"""The paper's figures (quick mode), calibration, validation and report pages, on a real two-worker
LocalCluster; the REV criterion and the objective against hand-made answers; bad input at the CLI."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from grainlab.studies import calibration, htmlreport, paper, paper_figures, sweep
from grainlab import experiments
from grainlab.experiments import config
from grainlab.lab.triaxial import COLUMNS


def _cli(*args):
    p = subprocess.run([sys.executable, "-m", "grainlab", *args], capture_output=True, text=True, timeout=600)
    return p


@pytest.fixture(scope="module")
def figures(tmp_path_factory, dask_client):
    out = tmp_path_factory.mktemp("paper")
    return out, paper.run(["spheres", "fig9"], out, quick=True, client=dask_client, progress=False)


@pytest.mark.slow  # a minute or more: every sphere figure's runs, then a calibration on them
def test_every_sphere_figure_quick(figures, dask_client):
    out, written = figures
    assert list(written) == ["fig6", "fig7", "fig8", "fig14", "fig18", "fig20", "fig9"]
    info = json.loads((out / "sweep.json").read_text())
    needed = {r["folder"] for f in written.values() for r in f["runs"]}
    assert info["runs"] == len(needed) == 11 and info["counts"]["complete"] == 11  # shared runs run once
    for name, f in written.items():
        folder = out / name
        image = matplotlib.image.imread(folder / "figure.png")
        assert image.shape[0] > 300 and image.shape[1] > 500
        rows = list(csv.DictReader((folder / "data.csv").open()))
        assert rows, name
        stored = json.loads((folder / "figure.json").read_text())
        assert stored["statement"] == paper_figures.FIGURES[name].statement and stored["quick"] is True
        assert stored["verdict"] in ("holds", "does not hold", "not tested") and stored["verdict_text"]
        assert stored["failed_runs"] == 0
    # Fig. 6: the plotted porosities are the runs' own
    fig6 = list(csv.DictReader((out / "fig6" / "data.csv").open()))
    assert [int(r["n"]) for r in fig6] == list(paper_figures.REV_N_QUICK)
    for r, run in zip(fig6, written["fig6"]["runs"]):
        summary = json.loads((out / run["folder"] / "summary.json").read_text())
        assert float(r["n_b"]) == summary["initial"]["porosity"] and float(r["n_c"]) == summary["initial"]["local_porosity"]
    # Fig. 8: the data are the two runs' histories, and the verdict follows from them
    f8 = written["fig8"]
    assert f8["peak_q_ratio"] == pytest.approx(f8["peak_q_kPa"]["0.38"] / f8["peak_q_kPa"]["0"])
    assert (f8["verdict"] == "holds") == (f8["peak_q_ratio"] > 1 and f8["final_volumetric_strain"]["0.38"]
                                         < f8["final_volumetric_strain"]["0"])
    # a later call that needs the same runs (named otherwise by fig14's plan) finds them: nothing runs again
    again = paper.run(["fig14"], out, quick=True, client=dask_client, progress=False)
    assert {r["folder"] for r in again["fig14"]["runs"]} <= needed
    assert all(r["attempts"] == "1" for r in sweep.read_table(out))
    # the HTML page of the whole paper folder shows every figure
    page = htmlreport.write_report(out).read_text()
    assert all(f"Paper figure {name}" in page for name in written)


def _history(n_rows, q_peak, ev_end):
    eps = np.linspace(0.0, 0.2, n_rows)
    return {"axial_strain": eps, "q_kPa": q_peak * np.sin(np.pi * eps / 0.4), "volumetric_strain": ev_end * eps / 0.2}


def test_rev_criterion_against_hand_made_responses():
    def result(n, q, ev):
        return paper_figures.Result(f"N = {n}", {"n": n}, {}, _history(41, q, ev))

    # peak q 3 % and 10 % off the largest N; εv 0.004 and 0.002 off at the end
    res = [result(400, 1100.0, -0.05), result(2000, 1030.0, -0.054), result(7500, 1000.0, -0.056),
           result(14500, 1000.0, -0.058)]
    rev = paper_figures.rev_criterion(res)
    table = rev["against_largest_n"]
    assert table[400]["peak_q_relative_difference"] == pytest.approx(0.10)
    assert table[2000]["peak_q_relative_difference"] == pytest.approx(0.03)
    assert table[2000]["volumetric_strain_max_difference"] == pytest.approx(0.004)
    assert [table[n]["within"] for n in (400, 2000, 7500, 14500)] == [False, True, True, True]
    assert rev["smallest_converged_n"] == 2000
    res[1] = result(2000, 1030.0, -0.064)  # εv 0.006 off: 2000 is out, 7500 is the first converged
    assert paper_figures.rev_criterion(res)["smallest_converged_n"] == 7500


def test_paper_cli_list_and_unknown():
    p = _cli("paper", "list")
    assert p.returncode == 0 and all(name in p.stdout for name in paper_figures.FIGURES)
    p = _cli("paper", "fig99", "--out", "x")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "figure 'fig99': unknown" in p.stderr
    p = _cli("paper", "fig20", "--lab", "lab.csv", "--out", "x")
    assert p.returncode == 2 and "only the calibration figures (fig8, fig17) take a lab test" in p.stderr
    p = _cli("paper", "fig17", "--preset", "paper-polyhedra-set1", "--out", "x")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "--preset 'paper-polyhedra-set1': the figures take a sphere parameter set" in p.stderr


@pytest.mark.slow  # needs the figures' runs
def test_paper_cli_against_a_running_scheduler_reruns_nothing(figures, dask_client):
    out, _ = figures
    p = _cli("paper", "fig8", "--quick", "--out", str(out), "--scheduler", dask_client.scheduler.address)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.splitlines()[0])["figure"] == "fig8" and "to do" not in p.stderr


def _lab_from(run_folder: Path, path: Path) -> Path:
    rows = list(csv.DictReader((run_folder / "history.csv").open()))
    with path.open("w") as f:
        f.write("# synthetic lab test: a grainlab run with mu_r = 0.38\naxial_strain,q_kPa,volumetric_strain\n")
        for r in rows[1:]:
            f.write(f"{r['axial_strain']},{r['q_kPa']},{r['volumetric_strain']}\n")
    return path


def test_objective_is_zero_on_its_own_curve_and_weighted():
    h = _history(21, 1000.0, -0.05)
    rows = np.zeros((21, len(COLUMNS)))
    for c in h:
        rows[:, COLUMNS.index(c)] = h[c]
    lab = {c: h[c][1:] for c in h}
    assert calibration.objective(rows.tolist(), lab, {"q": 1.0, "ev": 1.0})["objective"] == pytest.approx(0.0, abs=1e-12)
    shifted = {**lab, "q_kPa": lab["q_kPa"] + 50.0, "volumetric_strain": lab["volumetric_strain"] + 0.005}
    j = calibration.objective(rows.tolist(), shifted, {"q": 2.0, "ev": 0.5})
    assert j["J_q"] == pytest.approx(2.0 * 50.0 / (1000.0 + 50.0), rel=1e-9)  # scale: the lab's largest |q|
    assert j["J_ev"] == pytest.approx(0.5 * 0.005 / 0.045, rel=1e-9)  # scale: the lab's largest |εv|, 0.05 − 0.005
    assert j["objective"] == pytest.approx(j["J_q"] + j["J_ev"])


def test_an_undrained_test_is_fitted_on_q_and_p_not_on_the_held_volume():
    h = _history(21, 1000.0, 0.0)
    rows = np.zeros((21, len(COLUMNS)))
    for c in h:
        rows[:, COLUMNS.index(c)] = h[c]
    rows[:, COLUMNS.index("p_kPa")] = 400.0 - 100.0 * np.linspace(0.0, 1.0, 21)
    lab = {c: h[c][1:] for c in h} | {"p_kPa": rows[1:, COLUMNS.index("p_kPa")] + 30.0,
                                      "volumetric_strain": np.full(20, 0.01)}  # an εv the run cannot follow
    j = calibration.objective(rows.tolist(), lab, {"q": 1.0, "ev": 1.0, "p": 2.0}, "undrained-compression")
    assert set(j) == {"objective", "rms_q", "rms_p", "J_q", "J_p"}  # εv is not a misfit at constant volume
    assert j["J_q"] == pytest.approx(0.0, abs=1e-12)
    # scale: the lab's largest p′, the run's at the first lab strain plus 30
    assert j["J_p"] == pytest.approx(2.0 * 30.0 / (400.0 - 100.0 / 20 + 30.0), rel=1e-9)
    drained = calibration.objective(rows.tolist(), lab, {"q": 1.0, "ev": 1.0, "p": 2.0}, "drained-compression")
    assert set(drained) == {"objective", "rms_q", "rms_ev", "J_q", "J_ev"}


def _spec_tests(tmp_path, runs: str, base: str = ""):
    (tmp_path / "d.csv").write_text("axial_strain,q_kPa,volumetric_strain\n0,0,0\n0.05,900,0.01\n0.12,800,-0.02\n")
    (tmp_path / "u.csv").write_text("axial_strain,q_kPa,volumetric_strain,p_kPa\n0,0,0,400\n0.08,600,0,300\n")
    (tmp_path / "e.csv").write_text("axial_strain,q_kPa,p_kPa\n0,0,400\n-0.06,-300,350\n")
    spec = tmp_path / "tests.toml"
    spec.write_text(f'preset = "toyoura-spheres"\n[base]\nn = 300\n{base}\n{runs}')
    return spec


DRAINED = '[[runs]]\nlabel = "d"\nporosity = 0.40\npath = "drained-compression"\nlab = "d.csv"\n'
UNDRAINED = '[[runs]]\nlabel = "u"\nporosity = 0.46\npath = "undrained-compression"\nlab = "u.csv"\n'
EXTENSION = '[[runs]]\nlabel = "e"\nporosity = 0.46\npath = "undrained-extension"\nlab = "e.csv"\n'


def test_calibration_tests_from_a_spec(tmp_path):
    tests = calibration.spec_tests(_spec_tests(tmp_path, DRAINED + UNDRAINED + EXTENSION), ["mu", "mu_r"])
    assert [t["label"] for t in tests] == ["d", "u", "e"]
    assert [t["config"]["axial_strain"] for t in tests] == [0.12, 0.08, -0.06]  # each lab's largest |εa|
    assert [t["config"]["n"] for t in tests] == [300] * 3 and tests[0]["config"]["emod"] == 291e6  # base, preset
    assert tests[1]["lab"] == str(tmp_path / "u.csv") and tests[1]["curves"]["p_kPa"].tolist() == [400.0, 300.0]
    held = calibration.spec_tests(_spec_tests(tmp_path, DRAINED, "axial_strain = 0.03"), ["mu"])
    assert held[0]["config"]["axial_strain"] == 0.03  # the spec's own strain wins over the lab's


@pytest.mark.parametrize("runs, base, message", [
    (DRAINED + UNDRAINED.replace('"u"', '"d"'), "", "two tests have the same label"),
    (DRAINED.replace("porosity", "mu = 0.5\nporosity"), "", "runs[0].mu is also set by --params"),
    (DRAINED, "mu_r = 0.1", "base.mu_r is also set by --params"),
    (EXTENSION.replace("e.csv", "d.csv"), "", "axial_strain must be in [-0.9, 0]"),
    (UNDRAINED.replace("u.csv", "e.csv"), "", "axial_strain must be in [0, 0.9]"),
    (UNDRAINED.replace("u.csv", "d.csv"), "", "no p_kPa column (needed with weight p=1 on the undrained-compression"),
    (DRAINED.replace('"d.csv"', "3"), "", "runs[0].lab = 3: must be a file name"),
    ('[[runs]]\nporosity = 0.4\n', "", "every [[runs]] entry needs a lab file"),
])
def test_calibration_tests_bad_spec(tmp_path, runs, base, message):
    with pytest.raises(ValueError) as err:
        calibration.spec_tests(_spec_tests(tmp_path, runs, base), ["mu", "mu_r"])
    assert message in str(err.value)


def test_a_trial_with_a_failed_test_scores_failed(tmp_path):
    tests = calibration.spec_tests(_spec_tests(tmp_path, DRAINED + UNDRAINED), ["mu"])
    h = _history(21, 900.0, -0.02)
    rows = np.zeros((21, len(COLUMNS)))
    for c in h:
        rows[:, COLUMNS.index(c)] = h[c]
    (tmp_path / "run").mkdir()
    with (tmp_path / "run" / "history.csv").open("w") as f:
        f.write(",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{v:g}" for v in r) for r in rows) + "\n")
    done = {"status": "complete", "error": None, "folder": "run"}
    failed = {"status": "failed", "error": "blew up", "folder": "none"}
    alone = calibration._trial([done], [0.5], tests[:1], ["mu"], calibration.WEIGHTS, tmp_path)
    assert alone["objective"] == alone["J"] < calibration.FAILED and alone["status"] == "complete"
    pair = calibration._trial([done, failed], [0.5], tests, ["mu"], calibration.WEIGHTS, tmp_path)
    assert pair["objective"] == calibration.FAILED and pair["J"] == alone["J"]  # not the mean of 1000 and J
    assert pair["status"] == "failed" and pair["error"] == "blew up" and pair["t2_folder"] == "none"


def test_calibrate_cli_takes_a_lab_or_a_spec(tmp_path):
    spec = _spec_tests(tmp_path, DRAINED + UNDRAINED)
    common = ("--params", "mu", "--bounds", "0.2:0.8", "--out", str(tmp_path / "o"))
    for args, message in ((("--lab", str(tmp_path / "d.csv"), "--tests", str(spec)), "give one of them"),
                          ((), "give one of them"),
                          (("--tests", str(spec), "--n", "500"), "--tests: --n is set on the command line"),
                          (("--lab", str(tmp_path / "u.csv"), "--path", "undrained-compression"),
                           "the calibration test of --lab is a drained compression"),
                          (("--lab", str(tmp_path / "d.csv"), "--weights", "q=0,ev=0"),
                           "--weights: q=0, ev=0: a drained-compression test is fitted on q and ev")):
        p = _cli("calibrate", *common, *args)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and message in p.stderr, p.stderr


@pytest.mark.slow  # a minute or more: every sphere figure's runs, then a calibration on them
def test_calibrate_recovers_a_known_rolling_resistance_then_validate(figures, dask_client, tmp_path):
    out, written = figures
    truth = next(r for r in written["fig8"]["runs"] if r["label"] == "μr = 0.38")
    lab = _lab_from(out / truth["folder"], tmp_path / "lab.csv")
    base = {**paper_figures.QUICK["spheres"], "porosity": paper_figures.QUICK_POROSITY, "record_every": 0.002}
    cal = tmp_path / "cal"
    info = calibration.calibrate(calibration.lab_test(lab, base), ["mu_r"], [(0.0, 0.6)], cal, maxiter=1, popsize=5,
                                 client=dask_client, progress=False)
    assert info["trials"] == 10 and info["failed_trials"] == 0
    assert abs(info["best"]["mu_r"] - 0.38) <= 0.12  # within one Latin-hypercube stratum of 0.6 / 5
    trials = list(csv.DictReader((cal / "trials.csv").open()))
    assert min(float(t["objective"]) for t in trials) == info["best_objective"]
    assert info["best_by_generation"][-1] == info["best_objective"] and len(info["best_by_generation"]) == 2
    best = config.resolve(config=str(cal / "best.toml"))
    assert best["mu_r"] == info["best"]["mu_r"] and best["porosity"] == paper_figures.QUICK_POROSITY
    for name in ("fit.png", "objective.png", "table.csv", "table.parquet"):
        assert (cal / name).is_file()
    # rerun: every trial is already there, nothing runs again
    again = calibration.calibrate(calibration.lab_test(lab, base), ["mu_r"], [(0.0, 0.6)], cal, maxiter=1, popsize=5,
                                  client=dask_client, progress=False)
    assert again["best"] == info["best"]
    assert all(r["attempts"] == "1" for r in sweep.read_table(cal))
    # validate the best set on the lab test and on a looser sample
    spec = tmp_path / "tests.toml"
    spec.write_text(f"""name = "validation"
preset = "paper-spheres"
[base]
n = 400
psd = "uniform-1.7"
porosity = {paper_figures.QUICK_POROSITY}
axial_strain = 0.01
record_every = 0.002
[[runs]]
label = "calibration-test"
lab = "lab.csv"
[[runs]]
label = "looser"
porosity = 0.45
lab = "lab.csv"
""")
    val = calibration.validate(spec, tmp_path / "val", calibration.read_set(cal / "best.toml"), client=dask_client,
                               progress=False)
    tests = {t["test"]: t for t in val["tests"]}
    peak = float(calibration.read_lab(lab, {"q": 1.0, "ev": 1.0})["q_kPa"].max())
    assert tests["calibration-test"]["rms_q_kPa"] == pytest.approx(info["best_parts"]["rms_q"])
    assert tests["calibration-test"]["rms_q_kPa"] < 0.1 * peak
    assert tests["looser"]["rms_q_kPa"] > tests["calibration-test"]["rms_q_kPa"]  # the looser sample is weaker
    assert (tmp_path / "val" / "validation.png").is_file()
    page = htmlreport.write_report(cal).read_text()
    assert "Calibration" in page and "best_objective" in page


@pytest.mark.slow  # a minute or more: two truth runs, then up to 20 calibration runs
def test_calibrate_on_a_drained_and_an_undrained_test_recovers_a_known_friction(dask_client, tmp_path):
    """Both tests are grainlab runs with mu = 0.5; mu is fitted on the pair, each test on its own curves."""
    base = {"preset": "paper-spheres", "n": 200, "psd": "uniform-1.7", "porosity_tol": 0.01, "p0": 400e3,
            "record_every": 0.001, "mu": 0.5}
    states = {"d": {"porosity": 0.455, "path": "drained-compression", "axial_strain": 0.01},
              "u": {"porosity": 0.48, "path": "undrained-compression", "axial_strain": 0.01}}
    runs = ""
    for name, state in states.items():
        experiments.run_triaxial(config.complete({**base, **state}), tmp_path / name, progress=False)
        rows = list(csv.DictReader((tmp_path / name / "history.csv").open()))
        with (tmp_path / f"{name}.csv").open("w") as f:
            f.write("axial_strain,q_kPa,volumetric_strain,p_kPa\n")
            f.writelines(f"{r['axial_strain']},{r['q_kPa']},{r['volumetric_strain']},{r['p_kPa']}\n" for r in rows[1:])
        runs += (f'[[runs]]\nlabel = "{name}"\nporosity = {state["porosity"]}\npath = "{state["path"]}"\n'
                 f'lab = "{name}.csv"\n')
    fixed = "\n".join(f"{k} = {json.dumps(v)}" for k, v in base.items() if k not in ("preset", "mu"))
    (tmp_path / "tests.toml").write_text(f'preset = "paper-spheres"\n[base]\n{fixed}\n{runs}')
    tests = calibration.spec_tests(tmp_path / "tests.toml", ["mu"])
    cal = tmp_path / "cal"
    info = calibration.calibrate(tests, ["mu"], [(0.2, 0.8)], cal, maxiter=1, popsize=5, client=dask_client,
                                 progress=False)
    assert info["trials"] == 10 and info["failed_trials"] == 0
    assert len(sweep.read_table(cal)) <= 20  # a trial the optimiser proposes twice is run once
    assert abs(info["best"]["mu"] - 0.5) <= 0.12  # within one Latin-hypercube stratum of 0.6 / 5
    trials = list(csv.DictReader((cal / "trials.csv").open()))
    for t in trials:  # the objective is the mean of the two tests' misfits; the undrained one has no εv part
        assert float(t["objective"]) == pytest.approx((float(t["J"]) + float(t["t2_J"])) / 2, rel=1e-12)
        assert "t2_rms_ev" not in t and "rms_p" not in t and float(t["t2_J_p"]) >= 0.0
    assert [e["label"] for e in info["tests"]] == ["d", "u"] and (cal / "fit.png").is_file()


@pytest.mark.parametrize("args, message", [
    (["--params", "mu,foo", "--bounds", "0:1,0:1"], "'foo' is not a contact parameter"),
    (["--params", "mu", "--bounds", "0.5:0.2"], "lo must be below hi"),
    (["--params", "mu", "--bounds", "0:20"], "--bounds mu"),
    (["--params", "mu,mu_r", "--bounds", "0:1"], "give one lo:hi per parameter"),
    (["--params", "mu", "--bounds", "0:1", "--weights", "q=1,x=2"], "--weights: 'x' unknown"),
])
def test_calibrate_bad_input(tmp_path, args, message):
    lab = tmp_path / "lab.csv"
    lab.write_text("axial_strain,q_kPa,volumetric_strain\n0.01,100,0.001\n0.02,150,0.0\n")
    p = _cli("calibrate", "--lab", str(lab), "--out", str(tmp_path / "o"), *args)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and message in p.stderr, p.stderr


def test_lab_files_without_the_needed_columns(tmp_path):
    lab = tmp_path / "lab.csv"
    lab.write_text("axial_strain,q_kPa\n0.01,100\n0.02,150\n")
    p = _cli("calibrate", "--lab", str(lab), "--params", "mu", "--bounds", "0.2:0.8", "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "no volumetric_strain column" in p.stderr and p.stderr.count("\n") == 1
    assert calibration.read_lab(lab, {"q": 1.0, "ev": 0.0})["q_kPa"].tolist() == [100.0, 150.0]
    (tmp_path / "percent.csv").write_text("axial_strain,q_kPa,volumetric_strain\n1.0,100,0.1\n2.0,150,0.0\n")
    p = _cli("calibrate", "--lab", str(tmp_path / "percent.csv"), "--params", "mu", "--bounds", "0.2:0.8", "--out", "o")
    assert p.returncode == 2
    assert "axial_strain must be in [0, 0.9] (a fraction, compression > 0) for a drained" in p.stderr
    (tmp_path / "bad.csv").write_text("strain,q\n0.01,100\n")
    p = _cli("calibrate", "--lab", str(tmp_path / "bad.csv"), "--params", "mu", "--bounds", "0.2:0.8", "--out", "o")
    assert p.returncode == 2 and "needs a header with axial_strain" in p.stderr
    spec = tmp_path / "v.toml"
    spec.write_text("[base]\nn = 400\n[[runs]]\nmu = 0.5\n")
    p = _cli("validate", str(spec), "--out", str(tmp_path / "v"))
    assert p.returncode == 2 and "every [[runs]] entry needs a lab file" in p.stderr
    p = _cli("report", str(tmp_path / "nothing"))
    assert p.returncode == 2 and "not a folder" in p.stderr


def test_report_cli_writes_a_page(tmp_path):
    run = tmp_path / "run"
    experiments.run_triaxial(config.complete({"preset": "paper-spheres", "n": 100, "psd": "uniform-1.7", "porosity": 0.47,
                                              "porosity_tol": 0.05, "p0": 100e3, "axial_strain": 0.002}), run,
                             progress=False)
    p = _cli("report", str(run))
    assert p.returncode == 0 and json.loads(p.stdout)["report"] == str(run / "report.html")
    assert "<!DOCTYPE html>" in (run / "report.html").read_text()



def _result(label, q_peak=1000.0, ev_end=-0.05, z0=5.0, a0=0.0, p_min=300.0, **cfg):
    h = _history(21, q_peak, ev_end)
    h["coordination"] = np.full(21, z0)
    h["fabric_A"] = np.full(21, a0)
    h["p_kPa"] = np.linspace(400.0, p_min, 21)
    h["friction_angle_deg"] = np.linspace(0.0, 40.0, 21)
    base = {"porosity": 0.40, "p0": 400e3, "shapes": "spheres", "path": "drained-compression"}
    return paper_figures.Result(label, {**base, **cfg}, {}, h)


def test_figure_verdicts_against_hand_made_results():
    """Each figure's check on results built to satisfy or break the paper's statement."""
    order_curve = paper_figures.FIGURES["fig10"].check
    good = [_result("rounding 0.0001", 1200.0, -0.07), _result("rounding 0.01", 1100.0, -0.06),
            _result("rounding 0.5", 900.0, -0.03)]
    assert order_curve(good, False)["verdict"] == "holds"
    assert order_curve(good[::-1], False)["verdict"] == "does not hold"
    assert order_curve(good[:1], False)["verdict"] == "not tested"
    order_fabric = paper_figures.FIGURES["fig13"].check
    g = [_result("Group 1", z0=5.5, a0=-0.25), _result("Group 2", z0=5.0, a0=-0.10)]
    assert order_fabric(g, False)["verdict"] == "holds"
    g[1] = _result("Group 2", z0=5.0, a0=-0.30)  # more anisotropic: breaks it
    assert order_fabric(g, False)["verdict"] == "does not hold"
    sets = paper_figures.FIGURES["fig15"].check
    s = [_result("Set 1 (isotropic compaction)", 1000.0, a0=-0.2), _result("Set 2 (deposition)", 950.0, a0=0.26)]
    assert sets(s, False)["verdict"] == "holds"
    s[1] = _result("Set 2 (deposition)", 800.0, a0=0.26)  # 20 % weaker
    assert sets(s, False)["verdict"] == "does not hold"
    und = paper_figures.FIGURES["fig16"].check
    u = [_result("Set 1, extension", -600.0), _result("Set 2, extension", -300.0)]
    for r in u:
        r.history["q_kPa"] = np.linspace(0.0, r.history["q_kPa"].min(), 21)
    assert und(u, False)["verdict"] == "holds" and und(u[::-1][:1], False)["verdict"] == "not tested"
    contractive = paper_figures.FIGURES["fig20"].check
    pair = [_result("c", p_min=300.0, path="undrained-compression"), _result("e", p_min=200.0, path="undrained-extension")]
    assert contractive(pair, False)["verdict"] == "holds"
    pair[1] = _result("e", p_min=350.0, path="undrained-extension")
    assert contractive(pair, False)["verdict"] == "does not hold"
    z0 = paper_figures.FIGURES["fig22"].check
    both = [_result("s", z0=4.5), _result("p", z0=5.5, shapes="toyoura-g1")]
    assert z0(both, False)["verdict"] == "holds"
    assert z0([both[0], _result("p", z0=4.0, shapes="toyoura-g1")], False)["verdict"] == "does not hold"
    other_p0 = [_result("s", z0=4.5), _result("p", z0=5.5, shapes="toyoura-g1", p0=200e3)]  # not a pair: σ3 differs
    assert z0(other_p0, False)["verdict"] == "not tested"
    validation = paper_figures.FIGURES["fig18"].check
    v = [_result("a", 1200.0), _result("b", 900.0, porosity=0.45), _result("c", 700.0, p0=200e3)]
    assert validation(v, False)["verdict"] == "not tested"  # the fit needs the lab curves
    assert validation(v, False)["ordering_check"] == "holds"
    v[1] = _result("b", 1300.0, porosity=0.45)  # looser but stronger
    assert validation(v, False)["ordering_check"] == "does not hold"


def test_polyhedral_figures_plan_their_runs_from_the_paper():
    runs = dict(paper_figures.FIGURES["fig10"].runs(False))
    assert [c["rounding"] for c in runs.values()] == list(paper_figures.ROUNDINGS)
    assert all(c["preset"] == "paper-polyhedra-set1" and c["p0"] == 200e3 for c in runs.values())
    assert all(c["porosity"] == pytest.approx(0.671 / 1.671) for c in runs.values())
    fig21 = paper_figures.FIGURES["fig21"].runs(False)
    assert len(fig21) == 12 and {c["path"] for _, c in fig21} == {"undrained-compression", "undrained-extension"}
    assert {c["preset"] for _, c in fig21} == {"paper-polyhedra-set2"} and {c["p0"] for _, c in fig21} == {400e3}
    # both models address the same drained tests (Section 3.4): each one's calibration is among the other's
    spheres = [(c["porosity"], c["p0"]) for _, c in paper_figures.FIGURES["fig18"].runs(False)]
    poly = [(c["porosity"], c["p0"]) for _, c in paper_figures.FIGURES["fig19"].runs(False)]
    assert spheres == poly and (pytest.approx(0.668 / 1.668), 400e3) == spheres[0]
    assert (pytest.approx(0.671 / 1.671), 200e3) == spheres[1]
    fig17 = [c for _, c in paper_figures.FIGURES["fig17"].runs(False)]
    assert [c["preset"] for c in fig17] == ["paper-spheres", "paper-polyhedra-set2"]
    assert [c["p0"] for c in fig17] == [400e3, 200e3]
    groups = paper.check_names(["polyhedra"])
    assert groups[0] == "fig9" and "fig22" in groups and "fig8" not in groups
    assert paper.check_names(["all"]) == list(paper_figures.FIGURES)


@pytest.mark.slow
def test_polyhedral_figures_quick(tmp_path, dask_client):
    """Every polyhedral figure in quick mode (150 polyhedra to 1 %): about 20 minutes on 2 cores."""
    written = paper.run(["polyhedra"], tmp_path, quick=True, client=dask_client, progress=False)
    for name, f in written.items():
        assert f["failed_runs"] == 0, (name, f["runs"])
        assert (tmp_path / name / "figure.png").is_file() and f["verdict"] in ("holds", "does not hold", "not tested")
