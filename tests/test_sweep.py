"""Sweeps on Dask distributed: spec checks, a real two-worker LocalCluster, failures kept apart, a killed
worker whose run resumes from its checkpoint, and the CLI's bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from grainlab import experiments
from grainlab.experiments import config
from grainlab.studies import sweep

# A run of ~5 s: 400 spheres, narrow grading, loose, 1 % of axial strain
TINY = {"preset": "paper-spheres", "n": 200, "psd": "uniform-1.7", "porosity": 0.46, "axial_strain": 0.01,
        "record_every": 0.002}


def _spec(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = """
name = "t"
preset = "paper-spheres"
[base]
n = 200
psd = "uniform-1.7"
porosity = 0.46
axial_strain = 0.01
record_every = 0.002
"""


@pytest.fixture
def client(dask_client):
    return dask_client


# -- specs -------------------------------------------------------------------------------------------
def test_expand_grid_seeds_and_runs(tmp_path):
    spec = sweep.read_spec(_spec(tmp_path, "seeds = [1, 2]\n" + BASE + "[grid]\nmu_r = [0.0, 0.38]\n"
                                 "[[runs]]\np0 = 200e3\n[[runs]]\np0 = 400e3\nlabel = 'dense'\n"))
    jobs = sweep.expand(spec, tmp_path / "out")
    assert len(jobs) == 2 * 2 * 2
    combos = {(j.config["p0"], j.config["mu_r"], j.config["seed"]) for j in jobs}
    assert combos == {(p, m, s) for p in (200e3, 400e3) for m in (0.0, 0.38) for s in (1, 2)}
    assert all(j.config["n"] == 200 and j.config["psd"] == "uniform-1.7" for j in jobs)
    assert len({j.folder for j in jobs}) == 8  # one folder each
    assert jobs[0].folder.name.startswith("p0=200000_mu_r=0_seed=1-")
    assert jobs[-1].folder.name.startswith("dense-")
    # the id depends on what the result depends on, not on how often the run checkpoints
    cfg = experiments.check_inputs(TINY)
    assert sweep.run_id(cfg) == sweep.run_id({**cfg, "checkpoint_every": 5.0})
    assert sweep.run_id(cfg) != sweep.run_id({**cfg, "mu": 0.5})
    # a parameter added later leaves the digests of the configs that keep its default as they were
    old = {k: v for k, v in cfg.items() if k != "deposition_weight"}
    assert sweep.run_id(cfg) == sweep.run_id(old)
    assert sweep.run_id(cfg) != sweep.run_id({**cfg, "deposition_weight": 1.0})


@pytest.mark.parametrize("top, text, message", [
    ("", "[grid]\nmu = [0.5]\nnope = 1\n", "grid.nope: unknown field"),
    ("", "[grid]\nmu_rr = [0.5]\n", "did you mean 'mu_r'"),
    ("", "[grid]\nmu = []\n", "grid.mu = []: empty"),
    ("", "[grid]\nmu = 0.5\n", "grid.mu = 0.5: must be a list"),
    ("", "", "no runs"),
    ("runs = []\n", "", "must be a non-empty list"),
    ("seeds = [1]\n", "[grid]\nseed = [1, 2]\n", "seeds: the field seed is also set"),
    ("", "[grid]\nmu = [0.5, 20.0]\n", "mu (spec, run mu=20) = 20.0: must be in [0, 10]"),
    ("", "[[runs]]\nmu = 0.5\n[grid]\nmu = [0.4]\n", "runs[0].mu: also in [grid]"),
    ("", "[[runs]]\nlab = 'missing.csv'\n", "missing.csv"),
    ("", "[[runs]]\nmu = 0.5\n[[runs]]\nmu = 0.5\n", "run mu=0.5: the same run as run mu=0.5"),
    ("", "[grid]\nmu = [0.5, 0.5]\n", "the same run as run mu=0.5 (same config and lab file; a value listed twice?)"),
    ("seeds = [1]\n", "[[runs]]\nseed = 2\n", "runs[0].seed: also in [grid] or seeds"),
])
def test_bad_specs(tmp_path, top, text, message):
    spec = sweep.read_spec(_spec(tmp_path, top + BASE + text))
    with pytest.raises(ValueError) as e:
        sweep.expand(spec, tmp_path / "out")
    assert message in str(e.value)


def test_unknown_top_level_field_and_bad_name(tmp_path):
    with pytest.raises(ValueError, match="spec: unknown field 'gird'; did you mean 'grid'"):
        sweep.expand(sweep.read_spec(_spec(tmp_path, BASE + "[gird]\nmu = [0.5]\n")), tmp_path)
    with pytest.raises(ValueError, match="name = 'a b'"):
        sweep.expand({"name": "a b", "grid": {"mu": [0.5]}}, tmp_path)


def test_lab_file_without_needed_columns(tmp_path):
    (tmp_path / "lab.csv").write_text("strain,q\n0.01,100\n")
    spec = sweep.read_spec(_spec(tmp_path, BASE + "[[runs]]\nlab = 'lab.csv'\n"))
    with pytest.raises(ValueError, match="needs a header with axial_strain"):
        sweep.expand(spec, tmp_path / "out")


# -- the command line: exit 2 and one line ------------------------------------------------------------
def _cli(*args, timeout=60):
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "grainlab", *args], capture_output=True, text=True, timeout=timeout)
    return p, time.monotonic() - t0


@pytest.mark.parametrize("extra, message", [
    ("[grid]\nmu = []\n", "grid.mu = []: empty"),
    ("[grdi]\nmu = [1]\n", "unknown field 'grdi'"),
])
def test_cli_bad_spec(tmp_path, extra, message):
    p, _ = _cli("sweep", str(_spec(tmp_path, BASE + extra)), "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and message in p.stderr and "Traceback" not in p.stderr


def test_cli_unreachable_scheduler_is_reported_within_the_timeout(tmp_path):
    spec = _spec(tmp_path, BASE + "[grid]\nmu = [0.5]\n")
    p, seconds = _cli("sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9",
                      "--timeout", "2")
    assert p.returncode == 2
    assert "no Dask scheduler reached within 2 s" in p.stderr and "Traceback" not in p.stderr
    assert seconds < 30  # the 2 s timeout plus start-up, never a hang
    p, _ = _cli("sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "not an address")
    assert p.returncode == 2 and "--scheduler = 'not an address': must be a scheduler address" in p.stderr


# -- a real cluster -----------------------------------------------------------------------------------
def test_sweep_records_failures_apart_and_resumes_nothing_twice(tmp_path, client, capsys):
    # porosity 0.36 is too dense for these spheres: found only by trying, so the run fails on its worker
    spec = _spec(tmp_path, BASE + "[[runs]]\nmu = 0.5\n[[runs]]\nmu = 0.6\n[[runs]]\nporosity = 0.36\n")
    out = tmp_path / "out"
    rows = sweep.sweep(spec, out, client=client)
    status = [r["status"] for r in rows]
    assert status == ["complete", "complete", "failed"]
    assert "too dense" in rows[2]["error"]
    assert "dashboard http" in capsys.readouterr().err
    table = sweep.read_table(out)
    assert [r["status"] for r in table] == status
    assert table[0]["mu"] == "0.5" and float(table[0]["peak_q_kPa"]) == rows[0]["peak_q_kPa"]
    import pyarrow.parquet as pq

    parquet = pq.read_table(out / "table.parquet").to_pylist()
    assert [r["run"] for r in parquet] == [r["run"] for r in rows]
    assert parquet[1]["peak_q_kPa"] == rows[1]["peak_q_kPa"] and parquet[2]["error"] == rows[2]["error"]
    info = json.loads((out / "sweep.json").read_text())
    assert info["counts"] == {"complete": 2, "failed": 1, "interrupted": 0, "pending": 0}
    assert info["varied"] == ["mu", "porosity"] and info["workers"] == 2 and info["finished"]
    for r in rows[:2]:  # each complete run is a full result folder
        summary = json.loads((out / r["folder"] / "summary.json").read_text())
        assert summary["status"] == "complete" and summary["inputs"]["mu"] == r["mu"]
    # rerun: nothing is run again, the failure is kept
    again = sweep.sweep(spec, out, client=client)
    assert [r["attempts"] for r in again] == [1, 1, 1]
    assert [r["status"] for r in again] == status and again[0]["peak_q_kPa"] == rows[0]["peak_q_kPa"]
    # asked to, the failed run is tried again (and fails again: same input)
    retried = sweep.sweep(spec, out, client=client, retry_failed=True)
    assert [r["attempts"] for r in retried] == [1, 1, 2] and retried[2]["status"] == "failed"


def test_killed_worker_loses_nothing_and_its_run_resumes(tmp_path, client):
    """SIGKILL the worker process in the middle of a run's loading: the other run completes, the killed
    one is rescheduled by Dask, resumes from its checkpoint and gives the history of an uninterrupted run."""
    cfg = {**TINY, "axial_strain": 0.02, "checkpoint_every": 0.2}
    out = tmp_path / "out"
    jobs = [sweep.make_job(experiments.check_inputs({**cfg, "mu": mu}), out, varied={"mu": mu}) for mu in (0.5, 0.6)]
    result = {}
    with sweep.Sweeper(out, client=client, progress=False) as sw:
        thread = threading.Thread(target=lambda: result.setdefault("rows", sw.run(jobs)))
        thread.start()
        victim = jobs[0].folder
        deadline = time.monotonic() + 180
        while not (victim / "checkpoint-previous.npz").is_file():  # two checkpoints of the loading written
            assert time.monotonic() < deadline and thread.is_alive(), "the run never reached its loading"
            time.sleep(0.05)
        pid = json.loads((victim / sweep.ATTEMPTS).read_text().splitlines()[0])["pid"]
        os.kill(pid, signal.SIGKILL)
        thread.join(timeout=300)
    assert not thread.is_alive()
    rows = result["rows"]
    assert [r["status"] for r in rows] == ["complete", "complete"]
    attempts = [json.loads(line) for line in (victim / sweep.ATTEMPTS).read_text().splitlines()]
    assert len(attempts) == 2 and attempts[1]["resume"] and attempts[1]["pid"] != pid
    assert rows[0]["attempts"] == 2 and rows[0]["resumes"] == 1 and rows[1]["attempts"] == 1
    # the same run without the kill, in this process: the same history to the last digit
    reference = tmp_path / "reference"
    experiments.run_triaxial(jobs[0].config, reference, progress=False)
    assert (victim / "history.csv").read_text() == (reference / "history.csv").read_text()


def test_a_second_sweep_on_the_same_folder_is_refused(tmp_path):
    with sweep.Sweeper(tmp_path / "out"):
        with pytest.raises(ValueError, match="a sweep is already running in this folder"):
            with sweep.Sweeper(tmp_path / "out"):
                pass
    with sweep.Sweeper(tmp_path / "out"):  # released at the end
        pass


def test_a_complete_run_that_started_away_from_its_porosity_before_0_11_is_redone(tmp_path, monkeypatch):
    """grainlab 0.11 holds the porosity once the test's friction is restored (lab/preparation.py): an earlier
    complete run that started away from its porosity (its sample settled once the test's friction was restored;
    no preparation.settled, which 0.11 writes) is run again from the start, not resumed from its last
    checkpoint; the others are kept, a run on a stored sample among them."""
    calls = []
    monkeypatch.setattr(experiments, "run_triaxial", lambda cfg, folder, **kw: calls.append(("run", kw)) or
                        {"status": "complete"})
    monkeypatch.setattr(experiments, "resume", lambda folder, **kw: calls.append(("resume", kw)))
    job = sweep.make_job(config.resolve("paper-spheres", overrides={k: v for k, v in TINY.items() if k != "preset"}),
                         tmp_path)
    job.folder.mkdir(parents=True)
    (job.folder / "run.json").write_text("{}")
    settled = {"status": "complete", "grainlab": "0.10.0", "preparation": {"compactions": 5},
               "inputs": {"porosity": 0.468, "porosity_tol": 0.002, "porosity_measure": "global"},
               "initial": {"porosity": 0.4599, "local_porosity": 0.468}}
    at_porosity = {**settled, "initial": {"porosity": 0.4675, "local_porosity": 0.46}}
    local = {**settled, "inputs": {**settled["inputs"], "porosity_measure": "local"}}
    for summary, redone in [(settled, True), ({**settled, "preparation": {"compactions": 5, "settled": []}}, False),
                            (at_porosity, False), (local, False), ({**settled, "status": "failed"}, False),
                            ({k: v for k, v in settled.items() if k != "preparation"}, False)]:  # a stored sample
        (job.folder / "summary.json").write_text(json.dumps(summary))
        calls.clear()
        sweep.execute(job)
        assert calls == ([("run", {"overwrite": True, "progress": False, "lab": None})] if redone else [])
        assert sweep._outdated(summary) is redone
