"""The experiment CLI: prepare, triaxial, result folders, configs and bad input."""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from grainlab.experiments import config
from grainlab.lab.triaxial import COLUMNS


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "grainlab", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ}, timeout=900)


# uniform sizes: 300 grains of the Toyoura curve scatter in n(μ) and need about twice the compactions; the
# default grading has its own tests (test_psd.py, test_bad_input.py, test_default_grading_is_toyoura below)
SMALL = ["--n", "300", "--psd", "uniform-1.7", "--porosity", "0.45", "--p0", "100e3", "--seed", "2"]
FAST = ["--inertial-number", "1e-3"]  # tests only: 10x the quasi-static default, to keep them short


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp("samples") / "s.npz"
    r = _cli("prepare", *SMALL, "--out", str(path))
    assert r.returncode == 0, r.stderr
    state = json.loads(r.stdout)
    assert state["porosity"] == pytest.approx(0.45, abs=0.002)
    return path


def test_prepare_then_triaxial_writes_a_complete_result_folder(sample, tmp_path):
    out = tmp_path / "cd"
    r = _cli("triaxial", *SMALL, *FAST, "--sample", str(sample), "--axial-strain", "0.006", "--record-every", "2e-3",
             "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        ["run.json", "config.toml", "checkpoint.npz", "checkpoint-previous.npz", "history.csv", "summary.json",
         "sample.png", "initial.vtk", "peak.vtk", "final.vtk", "q_axial_strain.png",
         "volumetric_axial_strain.png", "stress_path.png", "void_ratio_log_p.png", "fabric_axial_strain.png"])
    with open(out / "history.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 1 + 4  # initial row and one per 2e-3 of strain
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["inputs"]["n"] == 300 and summary["inputs"]["preset"] == "paper-spheres"
    assert summary["initial"]["porosity"] == pytest.approx(0.45, abs=0.003)
    assert summary["peak"]["q_kPa"] > 50
    assert summary["environment"]["threads"] >= 1
    # a non-empty folder is not overwritten unless asked
    r = _cli("triaxial", *SMALL, "--sample", str(sample), "--axial-strain", "0.002", "--out", str(out))
    assert r.returncode == 2 and "folder is not empty; use --overwrite" in r.stderr


def test_undrained_extension_from_a_toml_config(sample, tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('preset = "paper-spheres-no-rolling"\npath = "undrained-extension"\naxial_strain = -0.004\n'
                   'record_every = 0.002\n')
    out = tmp_path / "ue"
    r = _cli("triaxial", "--config", str(cfg), *SMALL, *FAST, "--sample", str(sample), "--out", str(out))
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["inputs"]["mu_r"] == 0.0 and summary["inputs"]["path"] == "undrained-extension"
    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["axial_strain"]) <= -0.004
    assert abs(float(rows[-1]["volumetric_strain"])) < 1e-4
    assert rows[-1]["excess_pore_pressure_kPa"] != ""


@pytest.mark.parametrize("args,text", [
    (["triaxial", "--preset", "paper-cubes", "--out", "x"], "preset = 'paper-cubes': must be one of paper-spheres"),
    (["triaxial", "--porosity", "1.5", "--out", "x"], "porosity (command line) = 1.5: must be in (0, 1)"),
    (["triaxial", "--p0=-400e3", "--out", "x"], "p0 (command line) = -400000.0: must be in (0, inf) Pa"),
    (["triaxial", "--p0", "abc", "--out", "x"], "--p0 = 'abc': must be a number"),
    (["triaxial", "--n", "12.5", "--out", "x"], "--n = '12.5': must be an integer"),
    (["triaxial", "--inertial-number", "nan", "--out", "x"], "inertial_number (command line) = nan"),
    (["triaxial", "--axial-strain", "-0.1", "--out", "x"], "--axial-strain = -0.1: must be > 0 (compression"),
    (["triaxial", "--path", "undrained-extension", "--axial-strain", "0.1", "--out", "x"],
     "--axial-strain = 0.1: must be < 0 (extension"),
    (["triaxial", "--path", "sideways", "--out", "x"], "path (command line) = 'sideways': must be one of"),
    (["triaxial", "--sample", "missing.npz", "--out", "x"], "sample 'missing.npz': no such file"),
    (["triaxial", "--config", "missing.toml", "--out", "x"], "config 'missing.toml': no such file"),
    (["triaxial", "--out", "x", "--threads", "0"], "--threads = '0': must be an integer >= 1"),
    (["prepare", "--out", "nowhere/s.npz"], "folder 'nowhere' does not exist"),
])
def test_bad_input_exits_2_with_one_line(args, text, tmp_path):
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert text in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "x" / "summary.json").exists()


def test_bad_config_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("porosty = 0.4\n")
    with pytest.raises(ValueError, match=r"unknown parameter 'porosty' \(config .*\); did you mean 'porosity'\?"):
        config.resolve(config=str(bad))
    bad.write_text("porosity = [0.4\n")
    with pytest.raises(ValueError, match=r"not valid TOML"):
        config.resolve(config=str(bad))
    bad.write_text('porosity = "dense"\n')
    with pytest.raises(ValueError, match=r"porosity \(config .*\) = 'dense': must be a number"):
        config.resolve(config=str(bad))
    (tmp_path / "corrupt.npz").write_bytes(b"garbage")
    r = _cli("triaxial", "--sample", str(tmp_path / "corrupt.npz"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "not a readable grainlab sample" in r.stderr


def test_resolution_order_preset_then_file_then_command_line(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('preset = "paper-spheres-no-rolling"\nmu = 0.5\np0 = 200e3\n')
    cfg = config.resolve(config=str(f), overrides={"p0": 300e3})
    assert (cfg["preset"], cfg["mu_r"], cfg["mu"], cfg["p0"]) == ("paper-spheres-no-rolling", 0.0, 0.5, 300e3)
    assert config.resolve(preset="paper-spheres", config=str(f))["mu_r"] == 0.38


def test_ctrl_c_stops_cleanly_with_what_was_recorded(sample, tmp_path):
    import signal
    import time

    out = tmp_path / "int"
    proc = subprocess.Popen([sys.executable, "-m", "grainlab", "triaxial", *SMALL, "--sample", str(sample),
                             "--axial-strain", "0.2", "--record-every", "1e-4", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (out / "history.csv").exists() or len((out / "history.csv").read_text().splitlines()) < 3:
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.2)
    assert not (out / "summary.json").exists()  # running: the folder does not look finished
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["signal"] == "SIGINT"
    assert summary["last_checkpoint"]["rows"] == summary["rows"]  # checkpointed at the stop, resumable
    with open(out / "history.csv") as f:
        assert len(list(csv.reader(f))) - 1 == summary["rows"] >= 2


def test_reports_vtk_plots_and_lab_overlay(sample, tmp_path):
    import meshio
    import numpy as np

    lab = tmp_path / "lab.csv"
    lab.write_text("axial_strain,q_kPa,volumetric_strain\n0.0,0.0,0.0\n0.002,150.0,0.0005\n0.004,250.0,0.0\n")
    out = tmp_path / "rep"
    r = _cli("triaxial", *SMALL, *FAST, "--sample", str(sample), "--axial-strain", "0.004", "--record-every", "1e-3",
             "--lab", str(lab), "--out", str(out))
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["lab"]) == {"file", "q_kPa", "volumetric_strain"}
    q = summary["lab"]["q_kPa"]
    assert json.loads(r.stdout)["lab_rms"]["q_kPa"] == q["rms"] > 0
    assert (q["peak"]["lab"], q["peak"]["lab_axial_strain"]) == (250.0, 0.004)
    assert q["peak"]["error"] == pytest.approx(q["peak"]["model"] - 250.0, abs=1e-9)
    assert json.loads(r.stdout)["lab_peak_q_error_kPa"] == q["peak"]["error"]
    assert summary["lab"]["volumetric_strain"]["end"]["axial_strain"] == 0.004
    assert summary["lab"]["volumetric_strain"]["end"]["lab"] == 0.0
    for name in summary["plots"] + ["sample.png"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "excess_pore_pressure.png" not in summary["plots"]  # drained path
    assert len(summary["plots"]) == 5
    from grainlab.io import results

    arrays, _ = results.load_sample(sample)
    for name in ("initial.vtk", "peak.vtk", "final.vtk"):
        mesh = meshio.read(out / name)  # an independent reader
        assert mesh.points.shape == (300, 3)
        radius = mesh.point_data["radius"].reshape(-1)
        np.testing.assert_allclose(mesh.point_data["diameter"].reshape(-1), 2 * radius)
        np.testing.assert_array_equal(np.sort(radius), np.sort(arrays["radius"]))
    assert 0.3 < summary["initial"]["local_porosity"] < 0.5


@pytest.mark.parametrize("content,text", [
    ("strain,q\n0,1\n", "needs a header with axial_strain"),
    ("axial_strain,foo\n0,1\n", "no curve column"),
    ("axial_strain,q_kPa\n0,1\n0.1,abc\n", "row 3, column q_kPa: 'abc' is not a number"),
])
def test_bad_lab_files(content, text, tmp_path):
    lab = tmp_path / "lab.csv"
    lab.write_text(content)
    r = _cli("triaxial", "--lab", str(lab), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert r.returncode == 2 and text in r.stderr and "Traceback" not in r.stderr


def test_prepare_from_a_user_grading(tmp_path):
    grading = tmp_path / "g.csv"
    grading.write_text("diameter_mm,percent_passing\n0.12,0\n0.16,30\n0.20,100\n")
    out = tmp_path / "s.npz"
    # the grading is what is tested here: a wide tolerance keeps the first compaction (tuning: test_preparation)
    r = _cli("prepare", "--n", "200", "--porosity", "0.47", "--porosity-tol", "0.05", "--p0", "100e3", "--psd", str(grading),
             "--out", str(out))
    assert r.returncode == 0, r.stderr
    from grainlab.io import results

    arrays, meta = results.load_sample(out)
    d = 2 * arrays["radius"]
    assert d.max() / d.min() <= 0.20 / 0.12 + 1e-9  # the curve's size range, rescaled to the box
    assert meta["config"]["psd"] == str(grading)
    r = _cli("prepare", "--psd", str(tmp_path / "none.csv"), "--out", str(out))
    assert r.returncode == 2 and "psd = '" in r.stderr and "no built-in grading and no such file" in r.stderr


def test_prepare_by_deposition_from_the_cli(tmp_path):
    """The CLI's way to Section 2.4's deposition: the sample is deposited, within the tolerance asked and at
    p0. The tolerance is wide so that one or two depositions do (five at ± 0.004, 22 s); the tuning to a
    tight tolerance is the same code as the compaction's (test_preparation), and the deposition's own is
    checked at ± 0.002 behind ``slow`` (test_preparation.test_gravity_deposition_hits_the_target_porosity)."""
    out = tmp_path / "dep.npz"
    r = _cli("prepare", "--method", "deposition", "--n", "200", "--psd", "uniform-1.7", "--porosity", "0.48", "--p0", "100e3",
             "--porosity-tol", "0.02", "--out", str(out))
    assert r.returncode == 0, r.stderr
    from grainlab.io import results

    _, meta = results.load_sample(out)
    assert meta["config"]["method"] == "deposition"
    assert meta["state"]["porosity"] == pytest.approx(0.48, abs=0.02)
    assert meta["state"]["p_kPa"] == pytest.approx(100.0, rel=0.01)  # consistent after scaling to the box
    r = _cli("prepare", "--method", "pluviation", "--out", str(out))
    assert r.returncode == 2 and "method (command line) = 'pluviation': must be one of isotropic, deposition" in r.stderr


def test_wall_friction_and_time_step_safety_options_reach_the_loading(sample, tmp_path):
    from grainlab.experiments import checkpoint

    out = tmp_path / "rough"
    r = _cli("triaxial", *SMALL, *FAST, "--sample", str(sample), "--axial-strain", "0.002", "--wall-friction",
             "contact", "--timestep-safety", "0.4", "--mu", "0.5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    tx = checkpoint.read_latest(out)[0]
    assert np.all(tx.sim.walls.mu == 0.5) and np.all(tx.sim.walls.mu_r == 0.38)
    assert tx.sim.safety == 0.4
    assert tx.sim.dt == pytest.approx(0.4 * tx.sim.critical_timestep(), rel=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["peak"]["friction_angle_deg"] > 0 and "mechanical_coordination" in summary["initial"]


def test_default_grading_is_toyoura_and_pinned_only_when_a_file():
    from grainlab import experiments
    from grainlab.lab import grading as psd

    cfg = experiments.check_inputs({"n": 2000})
    assert cfg["psd"] == "toyoura" and experiments.grading_file(cfg) is None
    d, passing = psd.read_grading(psd.BUILTIN["toyoura"])
    sizes = 2.0 * experiments.radii_of(cfg)
    np.testing.assert_allclose(psd.mass_passing(sizes, d), passing, atol=0.04)  # 2 000 grains: a few % scatter
    for preset in config.PRESETS:  # spheres: the Toyoura curve; polyhedra: sizes over 1.7 (Section 2.4)
        want = "uniform-1.7" if preset.startswith("paper-polyhedra") else "toyoura"
        assert config.resolve(preset=preset)["psd"] == want


def test_the_deposition_weight_reaches_the_deposition(monkeypatch):
    """``deposition_weight`` (Set 2's preset: 1, the settled column weighs p0; otherwise 0.1) is what the
    deposition scales its enhanced gravity on; a compaction takes none."""
    from grainlab.experiments import inputs
    from grainlab.lab import preparation

    seen = {}

    class Stop(Exception):
        pass

    def fake(radius, porosity, p0, law, **options):
        seen.update(options)
        raise Stop

    monkeypatch.setattr(preparation, "prepare_deposition", fake)
    monkeypatch.setattr(preparation, "prepare_isotropic", fake)
    for cfg, want in (({"preset": "paper-polyhedra-set2", "n": 60}, 1.0),
                      ({"method": "deposition", "n": 200, "psd": "uniform-1.7"}, 0.1),
                      ({"method": "deposition", "n": 200, "psd": "uniform-1.7", "deposition_weight": 3.0}, 3.0),
                      ({"n": 200, "psd": "uniform-1.7"}, None)):
        seen.clear()
        with pytest.raises(Stop):
            inputs.prepare(config.complete(cfg))
        assert seen.get("weight_ratio") == want, cfg
    # the config of a run started before the parameter existed (resumed): the default
    old = {k: v for k, v in config.complete({"method": "deposition", "n": 200, "psd": "uniform-1.7"}).items()
           if k != "deposition_weight"}
    with pytest.raises(Stop):
        inputs.prepare(old)
    assert seen["weight_ratio"] == 0.1
