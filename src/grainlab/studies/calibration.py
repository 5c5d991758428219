"""Calibration of contact parameters on lab tests, and validation of a set on other tests.

``calibrate`` fits ``params`` (Table 3's names: emod, kn_ks, mu, mu_r) within ``bounds`` by SciPy's
differential evolution (a global, derivative-free optimiser that tolerates the noise of DEM
responses), one generation at a time: each generation's trials are runs of one sweep
(:class:`grainlab.studies.sweep.Sweeper`), in parallel, resumable. A trial runs every test (Section 3.4
calibrates on one drained test, :func:`lab_test`; :func:`spec_tests` reads several, e.g. a loose undrained
one beside it). Each test's misfit is

    J_t = w_q · RMS(q − q_lab) / max|q_lab| + w_v · RMS(εv − εv_lab) / max(max|εv_lab|, 1e-3)   (drained)
    J_t = w_q · RMS(q − q_lab) / max|q_lab| + w_p · RMS(p′ − p′_lab) / max p′_lab              (undrained)

at the lab's strains (the model read by linear interpolation, :func:`grainlab.experiments.report.lab_comparison`),
and the objective is the mean of the J_t. ``validate`` runs one set on the tests of a sweep spec whose
runs each name their lab file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from grainlab import __version__, experiments
from grainlab.experiments import config, report
from grainlab.io import results
from grainlab.studies import sweep
from grainlab.lab.triaxial import COLUMNS

CONTACT = ("emod", "kn_ks", "mu", "mu_r")  # the contact parameters of Table 3 (Eqs. 3-8)
FAILED = 1e3  # objective of a trial that did not complete (J of a fit is O(0.01-1))
CURVES = {"q": "q_kPa", "ev": "volumetric_strain", "p": "p_kPa"}
PARTS = ("rms_q", "rms_ev", "rms_p", "J_q", "J_ev", "J_p")
WEIGHTS = {"q": 1.0, "ev": 1.0, "p": 1.0}  # the default weights


def fitted(path: str) -> tuple[str, ...]:
    """The curves a test on ``path`` is fitted on: q and εv drained, q and p′ at constant volume."""
    return ("q", "ev") if path.startswith("drained") else ("q", "p")


def parse_params(text: str) -> list[str]:
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise ValueError(f"--params = {text!r}: name at least one of {', '.join(CONTACT)}")
    for p in names:
        if p not in CONTACT:
            raise ValueError(f"--params: {p!r} is not a contact parameter; allowed: {', '.join(CONTACT)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--params = {text!r}: a parameter is named twice")
    return names


def parse_bounds(text: str, params: list[str]) -> list[tuple[float, float]]:
    """``lo:hi`` per parameter, comma-separated, each inside the parameter's allowed range."""
    parts = [b.strip() for b in text.split(",")]
    if len(parts) != len(params):
        raise ValueError(f"--bounds = {text!r}: give one lo:hi per parameter ({len(params)}: {', '.join(params)})")
    out = []
    for name, part in zip(params, parts):
        try:
            lo, hi = (float(v) for v in part.split(":"))
        except ValueError:
            raise ValueError(f"--bounds {name} = {part!r}: must be lo:hi, two numbers") from None
        prm = config.SCHEMA[name]
        for v in (lo, hi):
            prm.check(v, f"--bounds {name}")
        if not lo < hi:
            raise ValueError(f"--bounds {name} = {part!r}: lo must be below hi")
        out.append((lo, hi))
    return out


def parse_weights(text: str) -> dict:
    """``q=W,ev=W,p=W`` (defaults 1, 1 and 1)."""
    w = dict(WEIGHTS)
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, _, value = part.partition("=")
        if key not in w:
            raise ValueError(f"--weights: {key!r} unknown; allowed: q, ev, p (e.g. q=1,ev=0.5)")
        try:
            w[key] = float(value)
        except ValueError:
            w[key] = math.nan
        if not (math.isfinite(w[key]) and w[key] >= 0):
            raise ValueError(f"--weights {key} = {value!r}: must be a number >= 0")
    if not any(w.values()):
        raise ValueError(f"--weights = {text!r}: at least one weight must be > 0")
    return w


def read_lab(path, weights: dict, test_path: str = "drained-compression", where: str = "--lab") -> dict:
    """The lab curves at ``path`` with every fitted curve of non-zero weight present; ``ValueError``
    otherwise, or if no fitted curve of the test's path has a weight."""
    keys = fitted(test_path)
    if not any(weights[k] > 0 for k in keys):
        raise ValueError(f"--weights: {', '.join(f'{k}={weights[k]:g}' for k in keys)}: a {test_path} test is fitted "
                         f"on {' and '.join(keys)}; give one of them a weight > 0")
    lab = report.read_lab(path)
    for key in keys:
        col = CURVES[key]
        if weights[key] > 0 and col not in lab:
            raise ValueError(f"{where} {str(path)!r}: no {col} column (needed with weight {key}={weights[key]:g} on the "
                             f"{test_path} path; set --weights {key}=0 to fit without it)")
    if len(lab["axial_strain"]) < 2:
        raise ValueError(f"{where} {str(path)!r}: needs at least two rows")
    return lab


def objective(history_rows, lab: dict, weights: dict, test_path: str = "drained-compression") -> dict:
    """J and its parts for a run's history against the lab curves (see the module docstring)."""
    cmp = report.lab_comparison(history_rows, lab)
    parts = {}
    for key in fitted(test_path):
        col = CURVES[key]
        if weights[key] == 0:
            continue
        if col not in cmp:  # no shared strain: as bad as a failed run
            return {"objective": FAILED}
        scale = max(np.max(np.abs(lab[col])), 1e-3) if key == "ev" else np.max(np.abs(lab[col]))
        parts[f"rms_{key}"] = cmp[col]["rms"]
        parts[f"J_{key}"] = float(weights[key] * cmp[col]["rms"] / scale)
    return {"objective": float(sum(v for k, v in parts.items() if k.startswith("J_"))), **parts}


def _history_rows(folder: Path):
    history = report.read_history(folder)
    if history is None:
        raise RuntimeError(f"run {str(folder)!r}: complete, but its history.csv has no rows")
    return report.history_rows(history)


def _save_png(fig, path: Path) -> None:
    fig.tight_layout()
    report.save_png(fig, path)


def _plot_curves(path: Path, curves: dict, title: str) -> None:
    """q–εa, εv–εa and the stress path q–p′ of each {label: (history rows, lab curves)}: model lines, lab
    crosses of the same colour (a lab path only where the file has p_kPa)."""
    fig, (aq, av, ap) = report.pyplot().subplots(1, 3, figsize=(15, 4))
    for k, (label, (rows, lab)) in enumerate(curves.items()):
        h, color = np.array(rows), f"C{k % 10}"
        eps = 100 * h[:, COLUMNS.index("axial_strain")]
        aq.plot(eps, h[:, COLUMNS.index("q_kPa")], color=color, label=label)
        av.plot(eps, 100 * h[:, COLUMNS.index("volumetric_strain")], color=color, label=label)
        ap.plot(h[:, COLUMNS.index("p_kPa")], h[:, COLUMNS.index("q_kPa")], color=color, label=label)
        every = max(1, len(lab["axial_strain"]) // 60)  # a dense lab file (a model curve) stays readable
        for ax, col, scale in ((aq, "q_kPa", 1.0), (av, "volumetric_strain", 100.0)):
            if col in lab:
                ax.plot(100 * lab["axial_strain"], scale * lab[col], "x", color=color, markevery=every)
        if "p_kPa" in lab and "q_kPa" in lab:
            ap.plot(lab["p_kPa"], lab["q_kPa"], "x", color=color, markevery=every)
    aq.set(xlabel="axial strain εa (%)", ylabel="deviatoric stress q (kPa)", title=title)
    av.set(xlabel="axial strain εa (%)", ylabel="volumetric strain εv (%, contraction > 0)")
    ap.set(xlabel="mean effective stress p′ (kPa)", ylabel="deviatoric stress q (kPa)", title="stress path")
    for ax in (aq, av, ap):
        ax.grid(alpha=0.3)
    aq.legend(fontsize=7)
    _save_png(fig, path)


def _plot_history(path: Path, trials: list[dict]) -> None:
    j = np.array([t["objective"] for t in trials])
    fig, ax = report.pyplot().subplots(figsize=(6, 4))
    ax.semilogy(np.arange(1, len(j) + 1), j, "o", ms=4, label="trial")
    ax.semilogy(np.arange(1, len(j) + 1), np.minimum.accumulate(j), "-", label="best so far")
    ax.set(xlabel="trial", ylabel="objective J")
    ax.grid(alpha=0.3)
    ax.legend()
    _save_png(fig, path)


def _lab_strain(where: str, lab, curves: dict, path: str) -> float:
    """The lab's strain of largest magnitude (a test's default target), after checking the lab strains
    against the path: compression shortens the sample (εa in [0, 0.9]), extension lengthens it (εa in
    [-0.9, 0]); ``ValueError`` otherwise."""
    eps = curves["axial_strain"]
    lo, hi = (-0.9, 0.0) if path.endswith("extension") else (0.0, 0.9)
    if eps.min() < lo or eps.max() > hi:
        raise ValueError(f"{where} {str(lab)!r}: axial_strain must be in [{lo:g}, {hi:g}] (a fraction, compression "
                         f"> 0) for a {path} test; it spans [{eps.min():g}, {eps.max():g}]")
    return float(eps[np.argmax(np.abs(eps))])


def lab_test(lab, base: dict | None = None, weights: dict | None = None) -> list[dict]:
    """Section 3.4's calibration: one drained compression test, ``base`` (a config: preset, porosity, p0,
    n, ...; its axial strain defaults to the lab's largest) against the lab curves at ``lab``. The
    tests of :func:`calibrate`; ``ValueError`` for a bad file or config."""
    curves = read_lab(lab, weights or WEIGHTS)
    base = dict(base or {})
    if base.get("path", "drained-compression") != "drained-compression":
        raise ValueError(f"path = {base['path']!r}: the calibration test of --lab is a drained compression (Section "
                         f"3.4); name other paths in a --tests spec")
    largest = _lab_strain("--lab", lab, curves, "drained-compression")
    if base.get("axial_strain") is None:
        base["axial_strain"] = largest
    return [{"label": "calibration test", "lab": str(Path(lab).resolve()), "config": experiments.check_inputs(base),
             "curves": curves}]


def _refuse_twice(spec: dict, spec_path, names, flag: str) -> None:
    """``ValueError`` if a field of ``names`` (set by ``flag``) is also set anywhere in the spec."""
    runs = spec.get("runs") or []
    places = [("base", spec.get("base", {})), ("grid", spec.get("grid", {}))]
    places += [(f"runs[{i}]", r) for i, r in enumerate(runs)]
    for where, table in places:
        if not isinstance(table, dict):
            raise ValueError(f"spec {str(spec_path)!r}: {where} must be a table of config fields")
        for k in names:
            if k in table:
                raise ValueError(f"spec {str(spec_path)!r}: {where}.{k} is also set by {flag}; set it in one place")


def _lab_runs(spec: dict, spec_path) -> list:
    runs = spec.get("runs")
    if not isinstance(runs, list) or not runs or any(not isinstance(r, dict) or "lab" not in r for r in runs):
        raise ValueError(f"spec {str(spec_path)!r}: every [[runs]] entry needs a lab file (lab = \"FILE.csv\")")
    return runs


def spec_tests(spec_path, params, weights: dict | None = None) -> list[dict]:
    """The calibration tests of a sweep spec (validate's format: ``preset``, ``[base]``, ``[[runs]]`` each
    with its ``lab`` file and ``label``), none of them setting a fitted parameter; each test's axial strain
    defaults to its lab's largest. The tests of :func:`calibrate`."""
    spec = sweep.read_spec(spec_path)
    _refuse_twice(spec, spec_path, params, "--params")
    base, grid = spec.get("base", {}), spec.get("grid", {})
    for i, run in enumerate(_lab_runs(spec, spec_path)):
        where = f"spec {str(spec_path)!r}: runs[{i}].lab"
        if not isinstance(run["lab"], str):
            raise ValueError(f"{where} = {run['lab']!r}: must be a file name (a string)")
        lab = Path(spec["folder"]) / run["lab"]
        path = run.get("path", base.get("path", config.SCHEMA["path"].default))
        largest = _lab_strain(where, lab, report.read_lab(lab), path if isinstance(path, str) else "compression")
        if not any("axial_strain" in t for t in (run, base, grid)):
            run["axial_strain"] = largest
    tests = []
    for job in sweep.expand(spec, Path(spec["folder"])):
        where = f"spec {str(spec_path)!r}: {job.label or 'a run'}'s lab"
        curves = read_lab(job.lab, weights or WEIGHTS, job.config["path"], where)
        _lab_strain(where, job.lab, curves, job.config["path"])  # the path may come from [grid]
        tests.append({"label": job.label or Path(job.lab).stem, "lab": job.lab, "config": job.config,
                      "curves": curves})
    if len({t["label"] for t in tests}) != len(tests):
        raise ValueError(f"spec {str(spec_path)!r}: two tests have the same label; give each run its own label")
    return tests


def _prefix(k: int) -> str:
    """The column prefix of test ``k`` (0-based) in trials.csv: none for the first."""
    return "" if k == 0 else f"t{k + 1}_"


def _trial(rows, x, tests, params, weights, out) -> dict:
    """One trial's entry from its tests' sweep ``rows``: its objective (the mean of its tests' J, FAILED if
    any test failed or shares no strain with its lab) and, per test k, its parts and folder (test 1's
    columns unprefixed, test k's prefixed ``t{k}_``); ``status`` and ``error`` are the trial's."""
    entry, values = {p: float(v) for p, v in zip(params, x)}, []
    for k, (test, row) in enumerate(zip(tests, rows)):
        score = (objective(_history_rows(out / row["folder"]), test["curves"], weights, test["config"]["path"])
                 if row["status"] == "complete" else {"objective": FAILED})
        pre = _prefix(k)
        entry.update({f"{pre}{key}": v for key, v in score.items() if key != "objective"})
        entry[f"{pre}porosity0"] = _initial_porosity(out / row["folder"])
        entry.update({f"{pre}J": score["objective"], f"{pre}status": row["status"], f"{pre}error": row["error"],
                      f"{pre}folder": row["folder"]})
        values.append(score["objective"])
    entry["objective"] = FAILED if max(values) >= FAILED else float(np.mean(values))
    entry["status"] = "complete" if all(r["status"] == "complete" for r in rows) else "failed"
    entry["error"] = next((r["error"] for r in rows if r["error"]), None)
    return entry


def _initial_porosity(folder: Path):
    """The porosity the run's test started at (it may differ from the one asked: driver.porosity_warning)."""
    try:
        return json.loads((folder / "summary.json").read_text())["initial"]["porosity"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _check_optimiser(maxiter: int, popsize: int, seed: int) -> None:
    for name, value, low in (("--maxiter", maxiter, 0), ("--popsize", popsize, 1), ("--optimiser-seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} = {value!r}: must be an integer >= {low}")


def calibrate(tests, params, bounds, out, weights: dict | None = None, maxiter: int = 10, popsize: int = 5,
              seed: int = 1, **cluster) -> dict:
    """Fit ``params`` within ``bounds`` to ``tests`` (:func:`lab_test` or :func:`spec_tests`); trials in
    ``out/runs``, each running every test. Returns and writes ``calibration.json``; also ``trials.csv``,
    ``best.toml`` (the first test's config with the best set, for ``--config``), ``fit.png`` and
    ``objective.png``. ``cluster``: :class:`sweep.Sweeper`'s options."""
    from scipy.optimize import differential_evolution

    weights = weights or WEIGHTS
    _check_optimiser(maxiter, popsize, seed)
    out = Path(out)
    trials: list[dict] = []
    generation = [0]  # the optimiser's generation being evaluated

    def evaluate_generation(_func, xs):
        xs = [np.asarray(x, dtype=float) for x in xs]
        jobs = []
        for x in xs:
            varied = {p: float(v) for p, v in zip(params, x)}
            for t in tests:
                cfg = experiments.check_inputs({**t["config"], **varied})
                label = f"{t['label']} {_params_text(varied, params)}" if len(tests) > 1 else ""
                jobs.append(sweep.make_job(cfg, out, label=label, varied=varied))
        rows = sw.run(jobs, name="calibration")
        values = []
        for i, x in enumerate(xs):
            entry = _trial(rows[i * len(tests):(i + 1) * len(tests)], x, tests, params, weights, out)
            trials.append({"trial": len(trials) + 1, "generation": generation[0], **entry})
            values.append(entry["objective"])
        generation[0] += 1
        return values

    with sweep.Sweeper(out, **cluster) as sw:
        res = differential_evolution(lambda x: FAILED, bounds, workers=evaluate_generation, updating="deferred",
                                     maxiter=maxiter, popsize=popsize, seed=seed, polish=False, init="latinhypercube")
    columns = ["trial", "generation", *params, "objective"]
    for k in range(len(tests)):
        pre = _prefix(k)
        columns += [f"{pre}{c}" for c in ("J", *PARTS, "porosity0") if any(f"{pre}{c}" in t for t in trials)]
        columns += [f"{pre}status", f"{pre}error", f"{pre}folder"]
    columns += [c for c in ("status", "error") if c not in columns]
    results.write_csv(out / "trials.csv", columns, [[t.get(c) for c in columns] for t in trials])
    complete = [t for t in trials if t["status"] == "complete"]
    if not complete:
        raise RuntimeError(f"calibration: all {len(trials)} trials failed; the first: {trials[0]['error']} "
                           f"(trials in {out / 'trials.csv'})")
    best = min(complete, key=lambda t: t["objective"])
    if best["objective"] >= FAILED:
        raise RuntimeError(f"calibration: no trial shares a strain with the lab curves of every test (trials in "
                           f"{out / 'trials.csv'})")
    best_set = {p: best[p] for p in params}
    results.write_atomic(out / "best.toml", config.to_toml({**tests[0]["config"], **best_set}).encode())
    per_test = []
    for k, t in enumerate(tests):
        pre = _prefix(k)
        per_test.append({"label": t["label"], "lab": t["lab"], "J": best[f"{pre}J"], "folder": best[f"{pre}folder"],
                         "initial_porosity": best[f"{pre}porosity0"],
                         "parts": {c: best[f"{pre}{c}"] for c in PARTS if f"{pre}{c}" in best},
                         "test": {k2: t["config"][k2] for k2 in ("preset", "porosity", "p0", "n", "path",
                                                                  "axial_strain")}})
    _plot_curves(out / "fit.png", {f"{t['label']}: J = {e['J']:.3g}": (_history_rows(out / e["folder"]), t["curves"])
                                   for t, e in zip(tests, per_test)},
                 f"best: {_params_text(best, params)}, J = {best['objective']:.4g}")
    _plot_history(out / "objective.png", trials)
    info = {"grainlab": __version__, "lab": tests[0]["lab"], "params": params, "bounds": [list(b) for b in bounds],
            "weights": weights, "optimiser": {"method": "scipy.optimize.differential_evolution", "maxiter": maxiter,
                                              "popsize": popsize, "seed": seed, "init": "latinhypercube",
                                              "updating": "deferred", "message": res.message},
            "test": per_test[0]["test"], "tests": per_test, "objective_rule": "mean of the tests' J",
            "best": best_set, "best_objective": best["objective"], "best_parts": per_test[0]["parts"],
            "best_folder": per_test[0]["folder"], "trials": len(trials),
            "failed_trials": sum(t["status"] != "complete" for t in trials),
            "best_by_generation": [min(t["objective"] for t in trials if t["generation"] <= g)
                                   for g in range(generation[0])],
            "files": ["calibration.json", "trials.csv", "best.toml", "fit.png", "objective.png", "table.csv"]}
    results.write_json(out / "calibration.json", info)
    return info


def _params_text(row: dict, params) -> str:
    return ", ".join(f"{p} = {row[p]:.4g}" for p in params)


def read_set(path) -> dict:
    """The contact parameters of a TOML file (``best.toml`` of a calibration, or any config file)."""
    path = Path(path)
    data = config.load_toml(path, "--set")
    found = {k: data[k] for k in CONTACT if k in data}
    if not found:
        raise ValueError(f"--set {str(path)!r}: names none of {', '.join(CONTACT)}")
    return {k: config.SCHEMA[k].check(v, f"--set {path.name}") for k, v in found.items()}


def _friction_angles(history, lab: dict, config: dict) -> dict:
    """Peak φ′ of the model and of the lab curve (a drained lab file without p′: p′ = σ3 + q/3), over
    the rows with p′ > report.PHI_FLOOR·p0."""
    if "q_kPa" not in lab:
        return {}
    h = np.array(history, dtype=float)
    model = report.peak_friction_angle(h[:, COLUMNS.index("q_kPa")], h[:, COLUMNS.index("p_kPa")],
                                       report.PHI_FLOOR * config["p0"] / 1e3)
    if config["path"].startswith("drained"):
        lab = report.with_drained_p(lab, config["p0"] / 1e3)
    elif "p_kPa" not in lab:
        return {"peak_friction_angle_model_deg": model}
    ref = report.peak_friction_angle(lab["q_kPa"], lab["p_kPa"], report.PHI_FLOOR * config["p0"] / 1e3)
    return {"peak_friction_angle_model_deg": model, "peak_friction_angle_lab_deg": ref,
            "peak_friction_angle_error_deg": None if model is None or ref is None else model - ref}


def validate(spec_path, out, contact: dict | None = None, **cluster) -> dict:
    """Run the tests of the sweep spec at ``spec_path`` (each run naming its ``lab`` file) with the
    contact parameters ``contact`` (e.g. :func:`read_set` of a calibration's best.toml) into ``out``;
    report each test's errors against its lab curves. Writes ``validation.json``, ``validation.csv``
    and ``validation.png``."""
    spec = sweep.read_spec(spec_path)
    _lab_runs(spec, spec_path)
    if contact:
        _refuse_twice(spec, spec_path, contact, "--set")
        spec["base"] = {**spec.get("base", {}), **contact}
    out = Path(out)
    jobs = sweep.expand(spec, out)
    with sweep.Sweeper(out, **cluster) as sw:
        rows = sw.run(jobs, name=spec["name"], spec_text=Path(spec_path).read_text())
    tests, curves = [], {}
    for job, row in zip(jobs, rows):
        entry = {"test": job.label or job.folder.name, "lab": job.lab, "folder": row["folder"],
                 "status": row["status"], "error": row["error"], "porosity": job.config["porosity"],
                 "p0": job.config["p0"], "path": job.config["path"]}
        if row["status"] == "complete":
            history = _history_rows(job.folder)
            lab = report.read_lab(job.lab)
            cmp = report.lab_comparison(history, lab)
            for col, c in cmp.items():
                entry[f"rms_{col}"] = c["rms"]
                entry[f"end_model_{col}"], entry[f"end_lab_{col}"] = c["end"]["model"], c["end"]["lab"]
                entry[f"end_error_{col}"] = c["end"]["error"]
                if "peak" in c:
                    entry["peak_q_model_kPa"], entry["peak_q_lab_kPa"] = c["peak"]["model"], c["peak"]["lab"]
                    entry["peak_q_error_kPa"] = c["peak"]["error"]
                    entry["peak_q_relative_error"] = c["peak"]["relative_error"]
                if "smallest" in c:
                    entry["p_min_model_kPa"], entry["p_min_lab_kPa"] = c["smallest"]["model"], c["smallest"]["lab"]
                    entry["p_min_error_kPa"] = c["smallest"]["error"]
            entry.update(_friction_angles(history, lab, job.config))
            curves[entry["test"]] = (history, lab)
        tests.append(entry)
    columns = []
    for t in tests:
        columns += [k for k in t if k not in columns]
    results.write_csv(out / "validation.csv", columns, [[t.get(c) for c in columns] for t in tests])
    _plot_curves(out / "validation.png", curves, "model (lines), lab (crosses)")
    info = {"grainlab": __version__, "spec": str(Path(spec_path).resolve()), "set": contact or {}, "tests": tests,
            "failed": sum(t["status"] != "complete" for t in tests)}
    results.write_json(out / "validation.json", info)
    return info
