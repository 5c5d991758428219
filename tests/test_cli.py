"""The command line: version, benchmark output, and exit status 2 with one line on bad input."""

import json
import os
import subprocess
import sys

import pytest

import grainlab


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "grainlab", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=600)


def test_version():
    r = _cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"grainlab {grainlab.__version__}"


@pytest.mark.parametrize("args,text", [
    (["bench", "--n", "0"], "--n = '0': must be an integer >= 1"),
    (["bench", "--steps", "x"], "--steps = 'x': must be an integer >= 1"),
    (["bench", "--threads", "999"], "--threads = 999: must be in [1, "),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["compile", "--shape", "cube"], "argument --shape: invalid choice: 'cube'"),
    (["compile", "--method", "pluviation"], "argument --method: invalid choice: 'pluviation'"),
])
def test_bad_options_exit_2_with_one_line(args, text):
    r = _cli(*args)
    assert r.returncode == 2
    assert text in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_bench_prints_one_json_line_per_n(tmp_path):
    r = _cli("bench", "--n", "300", "--steps", "20", env={"GRAINLAB_CACHE": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(rows) == 1
    row = rows[0]
    for key in ("n", "threads", "steps", "contacts_mean", "seconds_per_step", "particle_steps_per_s",
                "contact_updates_per_s", "peak_rss_mb", "compile_s"):
        assert key in row
    assert row["n"] == 300 and row["steps"] == 20
    assert row["contacts_mean"] > 300  # a dense packing in contact: Z > 2
    assert 0.35 < row["porosity"] < 0.50
    assert row["particle_steps_per_s"] == pytest.approx(300 / row["seconds_per_step"])
    assert list(tmp_path.glob("bench/packing-n300-seed1.npz"))  # cached for the next run


@pytest.mark.polyhedra
def test_bench_polyhedra_prints_the_sphere_keys_and_the_ratio(tmp_path):
    """`grainlab bench --shape polyhedron`: the same JSON keys as the sphere bench, plus the sphere model
    at the same N timed in the same run."""
    env = {"GRAINLAB_CACHE": str(tmp_path)}
    sphere = json.loads(_cli("bench", "--n", "60", "--steps", "5", env=env).stdout)
    r = _cli("bench", "--shape", "polyhedron", "--n", "60", "--steps", "5", env=env)
    assert r.returncode == 0, r.stderr
    row = json.loads(r.stdout)
    assert set(sphere) <= set(row)
    assert row["shape"] == "polyhedron" and row["narrow_phase_failures"] == 0
    assert row["contacts_mean"] > 60
    assert row["polyhedron_over_sphere"] == pytest.approx(row["seconds_per_step"] / row["sphere_seconds_per_step"])
    assert list(tmp_path.glob("bench/packing-poly-n60-seed1.npz"))


def test_compile_refuses_an_unknown_kind():
    from grainlab.experiments import warmup

    with pytest.raises(ValueError, match="kind = 'cubes': must be one of spheres, polyhedra"):
        warmup.compile_kernels(("cubes",))
    with pytest.raises(ValueError, match="method = 'pluviation': must be one of isotropic, deposition"):
        warmup.compile_kernels(("spheres",), ("pluviation",))
    with pytest.raises(ValueError, match="method = '': must be one of isotropic, deposition"):
        warmup.compile_kernels(("spheres",), ())


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["sphere", "polyhedron"])
def test_after_compile_a_run_compiles_nothing(tmp_path, shape):
    """From an empty cache, `grainlab compile` leaves nothing for a run of another size to compile: Numba
    reports no cache entry saved during the run (the kernels' signatures are those of real runs)."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    r = _cli("compile", "--shape", shape, env=env)
    assert r.returncode == 0, r.stderr
    assert list(json.loads(r.stdout)["compile_s"]) == [{"sphere": "spheres", "polyhedron": "polyhedra"}[shape]]
    run = (["--preset", "paper-spheres", "--n", "300", "--psd", "uniform-1.7", "--porosity", "0.44"] if shape == "sphere"
           else ["--preset", "paper-polyhedra-set2", "--n", "60", "--porosity", "0.47", "--porosity-tol", "0.05"])
    r = _cli("triaxial", *run, "--p0", "200e3", "--path", "undrained-extension", "--axial-strain", "-0.001",
             "--out", str(tmp_path / "run"), env={**env, "NUMBA_DEBUG_CACHE": "1"})
    assert r.returncode == 0, r.stderr
    log = r.stdout + r.stderr
    assert "[cache] data loaded" in log and "[cache] data saved" not in log
