"""Runs that survive (issue 4): SIGKILL then resume, SIGTERM, determinism, failing cleanly."""

import json
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from grainlab.experiments import checkpoint, config
from grainlab import experiments
from grainlab.experiments import runfolder
from grainlab.lab.triaxial import Triaxial

SMALL = {"n": 300, "psd": "uniform-1.7", "porosity": 0.45, "p0": 100e3, "seed": 2}  # uniform: fewer compactions
# I = 1e-3 (tests only, 10× the quasi-static default) to 3 % strain: about 14 000 steps, 61 rows, 3 s
RUN = ["--n", "300", "--psd", "uniform-1.7", "--porosity", "0.45", "--p0", "100e3", "--seed", "2", "--inertial-number", "1e-3",
       "--axial-strain", "0.03", "--record-every", "5e-4", "--checkpoint-every", "0.2"]


def _cmd(*args):
    return [sys.executable, "-m", "grainlab", *args]


def _cli(*args, **kw):
    return subprocess.run(_cmd(*args), capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp("resume") / "s.npz"
    experiments.save_prepared(config.resolve(overrides=SMALL), path)
    return path


@pytest.fixture(scope="module")
def reference(sample, tmp_path_factory):
    """An uninterrupted run (2 threads)."""
    out = tmp_path_factory.mktemp("ref") / "run"
    r = _cli("triaxial", *RUN, "--sample", str(sample), "--threads", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def _wait_rows(out, rows, proc, limit=300):
    deadline = time.time() + limit
    while True:
        assert proc.poll() is None, "the run ended before it could be stopped"
        assert time.time() < deadline
        h = out / "history.csv"
        if h.exists() and len(h.read_text().splitlines()) - 1 >= rows:
            return
        time.sleep(0.05)


def test_same_inputs_give_bit_identical_results_and_thread_count_does_not_matter(sample, reference, tmp_path):
    for threads in ("2", "1"):
        out = tmp_path / f"t{threads}"
        r = _cli("triaxial", *RUN, "--sample", str(sample), "--threads", threads, "--out", str(out))
        assert r.returncode == 0, r.stderr
        assert (out / "history.csv").read_bytes() == (reference / "history.csv").read_bytes()
        a, b = (json.loads((d / "summary.json").read_text()) for d in (out, reference))
        assert a["steps"] == b["steps"] and a["peak"] == b["peak"] and a["final"] == b["final"]
        assert a["environment"]["threads"] == int(threads)
    run = json.loads((reference / "run.json").read_text())  # what a rerun needs
    assert run["config"]["seed"] == 2 and run["sample"]["sha256"]
    assert {"grainlab", "python", "numpy", "numba", "threads"} <= set(run["environment"])
    assert config.resolve(config=str(reference / "config.toml")) == run["config"]


def test_sigkill_mid_test_then_resume_gives_the_uninterrupted_history(sample, reference, tmp_path):
    out = tmp_path / "killed"
    # checkpoints every 20 ms of wall time (not 0.2 s): the compiled loop reaches row 20 in well under a
    # second, and the kill must find a checkpoint taken during the loading
    proc = subprocess.Popen(_cmd("triaxial", *RUN, "--checkpoint-every", "0.02", "--sample", str(sample), "--threads",
                                 "2", "--out", str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_rows(out, 20, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not (out / "summary.json").exists()  # killed: the folder does not look finished
    tx, state, _ = checkpoint.read_latest(out)
    assert len(tx.history) >= 2  # the run resumes from a checkpoint taken during the loading
    r = _cli("resume", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "history.csv").read_bytes() == (reference / "history.csv").read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    ref = json.loads((reference / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["steps"] == ref["steps"] and summary["final"] == ref["final"]
    assert summary["resumes"][0]["from_step"] == tx.sim.step_count
    r = _cli("resume", str(out))
    assert r.returncode == 2 and "already complete; nothing to resume" in r.stderr


def test_sigterm_checkpoints_and_stops_then_resumes(sample, reference, tmp_path):
    out = tmp_path / "term"
    proc = subprocess.Popen(_cmd("triaxial", *RUN, "--checkpoint-every", "1000", "--sample", str(sample),
                                 "--out", str(out)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_rows(out, 5, proc)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["signal"] == "SIGTERM"
    assert f"grainlab resume {out}" in summary["reason"]
    tx, _, _ = checkpoint.read_latest(out)
    assert len(tx.history) == summary["rows"] == summary["last_checkpoint"]["rows"] >= 5  # saved at the stop
    with runfolder.locked(out):  # another process runs there
        r = _cli("resume", str(out))
        assert r.returncode == 2 and "in use by another grainlab process" in r.stderr
    blob = (out / checkpoint.NAME).read_bytes()
    (out / checkpoint.NAME).write_bytes(blob[: len(blob) // 2])  # damaged: the previous one (step 0) is used
    r = _cli("resume", str(out), "--threads", "1")
    assert r.returncode == 0, r.stderr
    assert (out / "history.csv").read_bytes() == (reference / "history.csv").read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumes"][0]["checkpoint"] == checkpoint.PREVIOUS
    assert checkpoint.read_latest(out)[2].name == checkpoint.NAME  # the damaged file was replaced


def test_resume_without_a_checkpoint_starts_again_from_the_recorded_inputs(sample, reference, tmp_path):
    out = tmp_path / "early"
    shutil.copytree(reference, out)
    for name in ("summary.json", "history.csv", checkpoint.NAME, checkpoint.PREVIOUS):
        (out / name).unlink()  # as if killed before the first checkpoint
    r = _cli("resume", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "history.csv").read_bytes() == (reference / "history.csv").read_bytes()


def test_a_failure_during_loading_keeps_the_last_checkpoint_and_the_rows(sample, tmp_path, monkeypatch):
    """Energy is injected at one step (a blow-up): the run stops with a diagnosis, the rows recorded so far
    and the last checkpoint, taken before the failure, stay; resuming is refused."""
    drive = Triaxial.drive  # asked for before each run of compiled steps
    hit = {}

    def sabotage(tx):
        if len(tx.history) == 4 and not hit:
            hit["step"] = tx.sim.step_count
            tx.sim.damping = 0.0
            tx.sim.particles.vel[:] = np.random.default_rng(0).normal(size=tx.sim.particles.vel.shape)
        return drive(tx)

    monkeypatch.setattr(Triaxial, "drive", sabotage)
    cfg = {**SMALL, "inertial_number": 1e-3, "axial_strain": 0.01, "record_every": 5e-4, "checkpoint_every": 1e-9}
    out = tmp_path / "fail"
    summary = experiments.run_triaxial(cfg, out, sample=sample, progress=False)
    assert summary["status"] == "failed"
    assert "runaway kinetic energy" in summary["reason"]
    assert summary["rows"] == 4 == len((out / "history.csv").read_text().splitlines()) - 1
    tx, _, _ = checkpoint.read_latest(out)
    assert tx.sim.step_count <= hit["step"] and np.isfinite(tx.sim.particles.vel).all()
    assert summary["last_checkpoint"]["step"] == tx.sim.step_count
    with pytest.raises(ValueError, match=r"failed \(step .*resuming would repeat the failure"):
        experiments.resume(out)


def test_a_failure_before_the_loading_is_reported_in_the_summary(sample, tmp_path):
    out = tmp_path / "soft"
    r = _cli("triaxial", *RUN, "--sample", str(sample), "--emod", "1e4", "--out", str(out))  # far too soft for p0
    assert r.returncode == 1 and "Traceback" not in r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"].startswith("before the loading: step ")
    assert "overlap" in summary["reason"] and summary["rows"] == 0


def test_the_python_api_validates_with_the_same_schema(tmp_path):
    with pytest.raises(ValueError, match=r"unknown parameter 'porosty' \(python\); did you mean 'porosity'\?"):
        experiments.run_triaxial({"porosty": 0.4}, tmp_path / "x")
    with pytest.raises(ValueError, match=r"p0 \(python\) = -1.0: must be in \(0, inf\) Pa"):
        experiments.save_prepared({"p0": -1.0}, tmp_path / "s.npz")
    with pytest.raises(ValueError, match=r"checkpoint_every \(python\) = 0.0: must be in \(0, inf\) s"):
        experiments.run_triaxial({"checkpoint_every": 0.0}, tmp_path / "x")
    assert not (tmp_path / "x").exists()
    cfg = config.resolve(overrides={"n": 500})
    assert config.complete(cfg) == cfg


def test_sigkill_during_the_preparation_replays_the_finished_compactions(tmp_path):
    """No --sample: the run prepares its own. Killed after the first compaction of the friction tuning,
    the resumed run replays it from preparation.npz and ends with the uninterrupted history."""
    args = ["--n", "300", "--psd", "uniform-1.7", "--porosity", "0.47", "--p0", "100e3", "--seed", "3", "--inertial-number", "1e-3",
            "--axial-strain", "0.002", "--record-every", "5e-4"]
    ref, out = tmp_path / "ref", tmp_path / "killed"
    assert _cli("triaxial", *args, "--out", str(ref)).returncode == 0
    proc = subprocess.Popen(_cmd("triaxial", *args, "--out", str(out)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not (out / experiments.PREPARATION).exists():
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not (out / checkpoint.NAME).exists()
    r = _cli("resume", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "history.csv").read_bytes() == (ref / "history.csv").read_bytes()
    a, b = (json.loads((d / "summary.json").read_text())["preparation"] for d in (out, ref))
    assert a["replayed"] >= 1 and b["replayed"] == 0 and a["compactions"] == b["compactions"] >= 2
    assert a["mu_compaction"] == b["mu_compaction"]
    assert not (out / experiments.PREPARATION).exists()  # superseded by the loading checkpoint


def test_a_killed_prepare_replays_its_finished_compactions_when_run_again(tmp_path):
    args = ["prepare", "--n", "300", "--psd", "uniform-1.7", "--porosity", "0.47", "--p0", "100e3", "--seed", "3"]
    ref, out = tmp_path / "ref.npz", tmp_path / "s.npz"
    assert _cli(*args, "--out", str(ref)).returncode == 0
    proc = subprocess.Popen(_cmd(*args, "--out", str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    store = tmp_path / ".s.npz.preparation.npz"
    deadline = time.time() + 300
    while not store.exists():
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not out.exists()
    assert _cli(*args, "--out", str(out)).returncode == 0
    from grainlab.io import results

    (a, meta_a), (b, meta_b) = results.load_sample(out), results.load_sample(ref)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert meta_a["replayed_compactions"] >= 1 and meta_b["replayed_compactions"] == 0
    assert not store.exists()


def test_sigterm_during_the_preparation_stops_at_once_and_the_run_can_be_resumed(tmp_path):
    args = ["triaxial", "--n", "300", "--psd", "uniform-1.7", "--porosity", "0.47", "--p0", "100e3", "--seed", "3", "--inertial-number",
            "1e-3", "--axial-strain", "0.002", "--record-every", "1e-3", "--out", str(tmp_path / "run")]
    proc = subprocess.Popen(_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (tmp_path / "run" / "run.json").exists():
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.02)
    # early in the preparation: in the first of three compactions (each about 1.5 s) or, under load, still in
    # numba's loading of its compiled kernels, where the handler must not raise (grainlab.experiments.interrupts)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["signal"] == "SIGTERM" and summary["rows"] == 0
    r = _cli(*args)  # the same command again: the folder holds an unfinished run
    assert r.returncode == 2 and f"or continue the run there with: grainlab resume {tmp_path / 'run'}" in r.stderr
    r = _cli("resume", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "complete"


def test_a_signal_in_other_code_than_grainlabs_stops_the_part_once_grainlab_code_runs_again():
    """The handler does not raise into code that is not grainlab's (here a callback with a ctypes callback
    in it, which would drop the exception): the stop comes when grainlab's own code runs again."""
    import ctypes
    import os

    from grainlab import ContactLaw, Simulation, box
    from grainlab.experiments.interrupts import Interrupts
    from grainlab.lab import packing

    parts, lo, hi = packing.lattice_cloud(np.full(64, 1e-3), rng=np.random.default_rng(0))
    sim, stops, done = Simulation(parts, box(lo, hi), ContactLaw()), Interrupts(), []
    before = signal.getsignal(signal.SIGTERM)

    def callback(sim):
        if not done:
            os.kill(os.getpid(), signal.SIGTERM)
            ctypes.CFUNCTYPE(None)(lambda: sum(range(100_000)))()
            done.append(sim.step_count)

    with stops.catching(), pytest.raises(KeyboardInterrupt):
        stops.interruptible(sim.run, 100_000, callback, 100)
    assert done == [100] and stops.name == "SIGTERM" and sim.step_count < 100_000
    assert signal.getsignal(signal.SIGTERM) == before  # the handlers restored


def test_a_porosity_found_unreachable_by_the_preparation_exits_2_and_marks_the_folder_failed(tmp_path, capsys):
    from grainlab import cli

    out = tmp_path / "loose"
    args = ["triaxial", "--n", "50", "--psd", "uniform-1.7", "--porosity", "0.9", "--p0", "100e3", "--out", str(out)]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "porosity = 0.9: too loose for these spheres" in err and len(err.strip().splitlines()) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"].startswith("bad input: porosity = 0.9")
    assert cli.main(args) == 2  # the folder is not offered for resuming
    err = capsys.readouterr().err
    assert "folder is not empty; use --overwrite" in err and "resume" not in err
