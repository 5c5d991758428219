"""Bad input on the command line (issue 4): exit status 2 and one line naming the field, the value and what
is allowed; no traceback, nothing written that looks finished. Run in-process through ``cli.main``."""

import json

import pytest

from grainlab import __version__, cli, experiments

RUN_JSON = {"format": experiments.RUN_FORMAT, "version": experiments.RUN_VERSION, "config": {"n": 300},
            "environment": {"grainlab": __version__, "threads": 1}, "sample": None, "lab": None, "psd": None}


def _main(args, capsys):
    try:
        code = cli.main(args)
    except SystemExit as e:  # argparse errors
        code = e.code
    err = capsys.readouterr().err
    return code, err


def _files(tmp_path):
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "falling.csv").write_text("diameter_mm,percent_passing\n0.1,0\n0.2,70\n0.3,40\n0.4,100\n")
    (tmp_path / "over.csv").write_text("diameter_mm,percent_passing\n0.1,0\n0.2,100\n0.3,130\n")
    (tmp_path / "wide.csv").write_text("diameter_mm,percent_passing\n0.01,0\n0.02,1\n0.3,50\n1.0,100\n")
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "typed.toml").write_text('n = "many"\n')
    (tmp_path / "table.toml").write_text("[physics]\nmu = 0.5\n")
    (tmp_path / "preset.toml").write_text("preset = 3\n")
    (tmp_path / "float_seed.toml").write_text("seed = 1.5\n")
    (tmp_path / "notarun").mkdir()
    bad_json = tmp_path / "badjson"
    bad_json.mkdir()
    (bad_json / "run.json").write_text("{ not json")
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "run.json").write_text(json.dumps(RUN_JSON))
    (damaged / "checkpoint.npz").write_bytes(b"PK\x03\x04 truncated")
    (damaged / "checkpoint-previous.npz").write_bytes(b"")
    no_config = tmp_path / "noconfig"
    no_config.mkdir()
    (no_config / "run.json").write_text(json.dumps({k: v for k, v in RUN_JSON.items() if k != "config"}))
    old = tmp_path / "old"
    old.mkdir()
    (old / "run.json").write_text(json.dumps({**RUN_JSON, "environment": {"grainlab": "0.0.1", "threads": 1}}))


T = ["triaxial", "--out", "out"]
CASES = [
    (T + ["--p0", "0"], "p0 (command line) = 0.0: must be in (0, inf) Pa"),
    (T + ["--p0", "inf"], "p0 (command line) = inf: must be in (0, inf) Pa"),
    (T + ["--emod=-450e6"], "emod (command line) = -450000000.0: must be in (0, inf) Pa"),
    (T + ["--emod", "-450e6"], "argument --emod: expected one argument (write a negative value as --emod=-1e3)"),
    (T + ["--mu", "nan"], "mu (command line) = nan: must be in [0, 10]"),
    (T + ["--porosity", "0.2"], "porosity = 0.2: spheres cannot pack below 0.2595"),
    (T + ["--porosity", "1"], "porosity (command line) = 1.0: must be in (0, 1)"),
    (T + ["--n", "10"], "n (command line) = 10: must be an integer in [50, 10000000]"),
    (T + ["--seed", "-1"], "seed (command line) = -1: must be an integer in [0, 9223372036854775807]"),
    (T + ["--checkpoint-every", "0"], "checkpoint_every (command line) = 0.0: must be in (0, inf) s"),
    (T + ["--checkpoint-every=-inf"], "checkpoint_every (command line) = -inf"),
    (T + ["--record-every", "x"], "--record-every = 'x': must be a number"),
    (T + ["--threads", "100000"], "--threads = 100000: must be in [1, "),
    (T + ["--porosty", "0.4"], "unknown option '--porosty'; did you mean '--porosity'?"),
    (["triax", "--out", "out"], "invalid choice: 'triax'"),
    (T + ["--config", "typed.toml"], "n (config typed.toml) = 'many': must be an integer"),
    (T + ["--config", "table.toml"], "unknown parameter 'physics' (config table.toml)"),
    (T + ["--config", "preset.toml"], "preset = 3: must be a preset name"),
    (T + ["--config", "float_seed.toml"], "seed (config float_seed.toml) = 1.5: must be an integer"),
    (T + ["--sample", "empty.npz"], "sample 'empty.npz': not a readable grainlab sample"),
    (T + ["--lab", "empty.csv"], "--lab 'empty.csv': needs a header with axial_strain"),
    (T + ["--psd", "empty.csv"], "psd 'empty.csv': needs the header diameter_mm,percent_passing"),
    (T + ["--psd", "toyora"], "psd = 'toyora': no built-in grading and no such file; built-in: toyoura, uniform-R"),
    (T + ["--psd", "uniform-0.5"], "psd = 'uniform-0.5': uniform-R needs a size ratio R in [1, 10]"),
    (T + ["--psd", "uniform-x"], "psd = 'uniform-x': uniform-R needs a size ratio R in [1, 10]"),
    (T + ["--psd", "falling.csv"], "psd 'falling.csv': percent_passing must rise with diameter_mm"),
    (T + ["--psd", "over.csv"], "psd 'over.csv': row 4: percent_passing = '130', must be in [0, 100]"),
    (T + ["--psd", "wide.csv", "--n", "2000"], "psd = 'wide.csv': too wide; its 2000 sampled grains span a size "
     "ratio of"),
    (T + ["--n", "50"], "psd = 'toyoura': too coarse for n = 50 grains in the 200 x 200 x 300 mm box"),
    (T + ["--psd", "uniform-1.7", "--n", "50", "--porosity", "0.3"], "psd = 'uniform-1.7': too coarse for n = 50"),
    (T + ["--porosity-measure", "sphere"], "porosity_measure (command line) = 'sphere': must be one of global, local"),
    (T + ["--wall-friction", "rough"], "wall_friction (command line) = 'rough': must be one of none, contact"),
    (T + ["--timestep-safety", "1.5"], "timestep_safety (command line) = 1.5: must be in (0, 1]"),
    (["triaxial", "--out", "a_file"], "--out 'a_file': exists and is not a folder"),
    (["triaxial", "--out", "a_file/run"], "--out 'a_file/run': not writable"),
    (["resume", "missing"], "run 'missing': no such folder"),
    (["resume", "notarun"], "run 'notarun': not a grainlab run folder (no run.json)"),
    (["resume", "badjson"], "run 'badjson': run.json is not readable"),
    (["resume", "damaged"], "checkpoint 'damaged/checkpoint.npz': not a readable grainlab checkpoint"),
    (["resume", "damaged", "--checkpoint-every", "nan"], "checkpoint_every (command line) = nan"),
    (["resume", "noconfig"], "run 'noconfig': run.json has no valid 'config' entry"),
    (["resume", "old"], "run 'old': started with grainlab 0.0.1, this is grainlab"),
    (T + ["--kinetic-limit", "0"], "kinetic_limit (command line) = 0.0: must be in (0, inf)"),
    (T + ["--deposition-weight", "0"], "deposition_weight (command line) = 0.0: must be in (0, 100]"),
]


@pytest.mark.parametrize("args,text", CASES, ids=[" ".join(a[3:] or a) for a, _ in CASES])
def test_bad_input_exits_2_with_one_line(args, text, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _files(tmp_path)
    code, err = _main(args, capsys)
    assert code == 2, err
    assert text in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written
