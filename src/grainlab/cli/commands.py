"""Command-line interface: ``grainlab --version``, ``bench``, ``prepare``, ``triaxial``, ``resume``, ``shape``,
``import``, ``export``, ``sweep``, ``paper``, ``calibrate``, ``validate``, ``report``.

One table of commands, :data:`COMMANDS` (:mod:`grainlab.cli.table`), gives each command its arguments and
its handler; the parser is built from it and a command line dispatched through it.

Bad input exits with status 2 and one line naming the option, the value and what is allowed.
"""

from __future__ import annotations

import argparse
import math
import sys

from grainlab import __version__
from grainlab.cli import shape
from grainlab.cli.table import Command, add_commands, handler
from grainlab.engine.simulation import SimulationError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, no usage dump
        if message.endswith("expected one argument"):  # "--p0 -4e5": argparse reads -4e5 as an option
            option = message.split()[1].rstrip(":")
            message += f" (write a negative value as {option}=-1e3)"
        sys.stderr.write(f"grainlab: error: {message}\n")
        sys.exit(2)


def _positive_int(name, low: int = 1):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be an integer >= {low}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be an integer >= {low}")
        return v
    return parse


def _positive_float(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a number > 0")
        return v
    return parse


def _schema_value(param):
    """argparse type for a schema parameter: numbers parsed here, ranges checked by config.resolve."""
    def parse(text):
        if param.choices or param.kind is str:
            return text
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{param.name.replace('_', '-')} = {text!r}: must be a number") from None
        if param.kind is int:
            if not v.is_integer():
                raise argparse.ArgumentTypeError(f"--{param.name.replace('_', '-')} = {text!r}: must be an integer")
            return int(v)
        return v
    return parse


def _threads_option(p: argparse.ArgumentParser, help: str = "Numba threads (default: all)") -> None:
    p.add_argument("--threads", type=_positive_int("--threads"), default=None, help=help)


def _experiment_options(p: argparse.ArgumentParser, names, threads: bool = True) -> None:
    from grainlab.experiments.config import PRESETS, SCHEMA

    p.add_argument("--preset", default=None, help=f"parameter set: {', '.join(PRESETS)} (default paper-spheres)")
    p.add_argument("--config", metavar="FILE.toml", default=None, help="TOML file of parameters (and preset)")
    for name in names:
        prm = SCHEMA[name]
        unit = f" [{prm.unit}]" if prm.unit else ""
        p.add_argument(f"--{name.replace('_', '-')}", dest=name, type=_schema_value(prm), default=None,
                       metavar=("FILE" if prm.kind is str else prm.kind.__name__.upper()) if not prm.choices
                       else "{" + ",".join(prm.choices) + "}",
                       help=f"{prm.help}{unit} (default {prm.default})")
    if threads:
        _threads_option(p)


PREPARE = ("emod", "kn_ks", "mu", "mu_r", "n", "psd", "shapes", "rounding", "density", "method", "compaction",
           "deposition_weight", "porosity", "porosity_measure", "p0", "porosity_tol", "stress_tol", "unbalanced_tol", "seed", "damping")
TRIAXIAL = PREPARE + ("path", "axial_strain", "inertial_number", "record_every", "timestep_safety", "wall_friction",
                      "checkpoint_every", "kinetic_limit")


def _cluster_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="an existing Dask scheduler (default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=_positive_int("--workers"), default=None,
                   help="LocalCluster worker processes (default: the cores over --threads-per-run)")
    p.add_argument("--threads-per-run", dest="threads_per_run", type=_positive_int("--threads-per-run"), default=1,
                   help="Numba threads of each run (default 1: one run per core)")
    p.add_argument("--timeout", type=_positive_float("--timeout"), default=10.0,
                   help="seconds to reach --scheduler before giving up (default 10)")


def _cluster(args) -> dict:
    return {"scheduler": args.scheduler, "workers": args.workers, "threads_per_run": args.threads_per_run,
            "timeout": args.timeout}


def _set_threads(threads) -> None:
    import numba

    if threads is not None:
        if threads > numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"--threads = {threads}: must be in [1, {numba.config.NUMBA_NUM_THREADS}]")
        numba.set_num_threads(threads)


def _resolved(args, names) -> dict:
    """The parameters of an experiment command: defaults, --preset, --config, the options ``names``, checked."""
    from grainlab.experiments import config

    return config.resolve(args.preset, args.config, {k: getattr(args, k) for k in names})


def _exit_status(summary: dict) -> int:
    import signal

    if summary["status"] == "complete":
        return 0
    if summary["status"] == "interrupted":
        return 128 + int(signal.Signals[summary.get("signal", "SIGINT")])
    return 1


def _report(out, summary: dict) -> int:
    import json

    peak = summary.get("peak", {})
    line = {"out": str(out), "status": summary["status"], "peak_q_kPa": peak.get("q_kPa"),
            "peak_friction_angle_deg": peak.get("friction_angle_deg")}
    if "lab" in summary:
        curves = {k: v for k, v in summary["lab"].items() if isinstance(v, dict)}
        line["lab_rms"] = {k: v["rms"] for k, v in curves.items()}
        if "peak" in curves.get("q_kPa", {}):
            line["lab_peak_q_error_kPa"] = curves["q_kPa"]["peak"]["error"]
    if summary["status"] != "complete":
        line["reason"] = summary.get("reason")
    print(json.dumps(line))
    return _exit_status(summary)


# -- the commands: arguments, then handler -------------------------------------------------------------
def _bench_options(b: argparse.ArgumentParser) -> None:
    b.add_argument("--n", type=_positive_int("--n"), action="append",
                   help="number of spheres (repeatable; default 1000, 7500, 30000, 100000)")
    b.add_argument("--steps", type=_positive_int("--steps"), default=1000, help="timed steps per N (default 1000)")
    _threads_option(b)
    b.add_argument("--seed", type=int, default=1, help="packing seed (default 1)")
    b.add_argument("--shape", default="sphere", choices=("sphere", "polyhedron"),
                   help="sphere packings, or the Toyoura polyhedra (then also timed against spheres of the same N)")
    b.add_argument("--export", metavar="DIR", default=None,
                   help="also write each packing and its law for the peer codes (benchmarks/peers/)")


def _bench(args) -> int:
    from grainlab.studies import bench

    _set_threads(args.threads)
    bench.main(args.n or bench.SIZES, args.steps, args.threads, args.seed, args.export, args.shape)
    return 0


def _compile_options(c: argparse.ArgumentParser) -> None:
    c.add_argument("--shape", default="all", choices=("all", "sphere", "polyhedron"),
                   help="the kernels of which body kind to compile (default all)")
    c.add_argument("--method", default="all", choices=("all", "isotropic", "deposition"),
                   help="the kernels of which preparation to compile besides the loading's (default all)")


def _compile(args) -> int:
    import json

    from grainlab.experiments import warmup

    kinds = {"all": warmup.KINDS, "sphere": ("spheres",), "polyhedron": ("polyhedra",)}[args.shape]
    methods = warmup.METHODS if args.method == "all" else (args.method,)
    print(json.dumps({"compile_s": warmup.compile_kernels(kinds, methods)}))
    return 0


def _prepare_options(pr: argparse.ArgumentParser) -> None:
    _experiment_options(pr, PREPARE)
    pr.add_argument("--out", required=True, metavar="FILE.npz", help="sample file to write")


def _prepare(args) -> int:
    import json

    from grainlab import experiments

    _set_threads(args.threads)
    meta = experiments.save_prepared(_resolved(args, PREPARE), args.out)
    print(json.dumps({"sample": args.out, **meta["state"], "mu_compaction": meta["mu_compaction"]}))
    return 0


def _triaxial_options(tr: argparse.ArgumentParser) -> None:
    _experiment_options(tr, TRIAXIAL)
    tr.add_argument("--sample", metavar="FILE.npz", default=None, help="sample written by grainlab prepare")
    tr.add_argument("--out", required=True, metavar="DIR", help="result folder (history.csv, summary.json)")
    tr.add_argument("--overwrite", action="store_true", help="replace the results in a non-empty --out folder")
    tr.add_argument("--lab", metavar="FILE.csv", default=None,
                    help="laboratory curves (axial_strain, q_kPa, volumetric_strain, ...) to overlay and compare")


def _triaxial(args) -> int:
    from grainlab import experiments

    _set_threads(args.threads)
    summary = experiments.run_triaxial(_resolved(args, TRIAXIAL), args.out, sample=args.sample,
                                       overwrite=args.overwrite, lab=args.lab)
    return _report(args.out, summary)


def _resume_options(rs: argparse.ArgumentParser) -> None:
    from grainlab.experiments.config import SCHEMA

    rs.add_argument("run", metavar="RUN_DIR", help="result folder of the run")
    _threads_option(rs, "Numba threads (default: those of the run; results do not depend on it)")
    rs.add_argument("--checkpoint-every", dest="checkpoint_every", type=_schema_value(SCHEMA["checkpoint_every"]),
                    default=None, metavar="FLOAT", help="wall-clock seconds between checkpoints [s] (default: the run's)")


def _resume(args) -> int:
    from pathlib import Path

    import numba

    from grainlab import experiments

    if args.threads is None:  # the run's own count, where this machine has that many
        recorded = experiments.read_run(Path(args.run))["environment"].get("threads", 1)
        args.threads = max(1, min(recorded if isinstance(recorded, int) else 1, numba.config.NUMBA_NUM_THREADS))
    _set_threads(args.threads)
    return _report(args.run, experiments.resume(args.run, checkpoint_every=args.checkpoint_every))


def _exchange_options(p: argparse.ArgumentParser, format_help: str, out: str, out_help: str) -> None:
    """The options import and export share: --format, --out (``out``: its metavar), --units."""
    from grainlab.io.formats import FORMATS
    from grainlab.io.packing import UNITS

    p.add_argument("--format", required=True, choices=FORMATS, help=format_help)
    p.add_argument("--out", required=True, metavar=out, help=out_help)
    p.add_argument("--units", default="m", choices=tuple(UNITS), help="length unit of the file (default m)")


def _import_options(im: argparse.ArgumentParser) -> None:
    im.add_argument("file", metavar="FILE", help="the packing file")
    _exchange_options(im, "the file's format", "FILE.npz", "sample file to write")
    im.add_argument("--axis", default="z", choices=("x", "y", "z"),
                    help="axial direction in the file, made grainlab's z (default z; YADE scripts often load along y)")
    im.add_argument("--box", default=None, metavar="XLO,YLO,ZLO,XHI,YHI,ZHI",
                    help="the box walls, in the file's units and axes (default: the file's box if it has one, "
                         "else the bounding box of the spheres)")
    im.add_argument("--density", type=float, default=2650.0, help="grain density [kg/m3] where the file has none "
                    "(default 2650)")
    im.add_argument("--overlap-tol", dest="overlap_tol", type=float, default=0.05,
                    help="largest accepted overlap, sphere-sphere or sphere-wall, as a fraction of the smaller "
                         "radius (default 0.05)")


def _parse_box(text):
    if text is None:
        return None
    parts = text.split(",")
    try:
        v = [float(x) for x in parts]
    except ValueError:
        v = []
    if len(v) != 6 or not all(map(math.isfinite, v)):
        raise ValueError(f"--box = {text!r}: must be six numbers xlo,ylo,zlo,xhi,yhi,zhi")
    return v[:3], v[3:]


def _import(args) -> int:
    import json

    from grainlab import experiments

    meta = experiments.import_packing(args.file, args.format, args.out, args.units, args.axis,
                                      _parse_box(args.box), args.density, args.overlap_tol)
    print(json.dumps({"sample": args.out, "n": meta["n"], **meta["imported"]}))
    return 0


def _export_options(ex: argparse.ArgumentParser) -> None:
    ex.add_argument("source", metavar="SAMPLE.npz|RUN_DIR", help="a sample file or a run folder (its last checkpoint)")
    _exchange_options(ex, "the format to write", "FILE", "file to write")
    ex.add_argument("--axis", default="z", choices=("x", "y", "z"), help="axial direction in the file (default z)")


def _export(args) -> int:
    import json

    from grainlab import experiments

    print(json.dumps(experiments.export_packing(args.source, args.format, args.out, args.units, args.axis)))
    return 0


def _sweep_options(sw: argparse.ArgumentParser) -> None:
    sw.add_argument("spec", metavar="SPEC.toml", help="the sweep: [base], [grid], [[runs]], seeds (docs/studies.md)")
    sw.add_argument("--out", required=True, metavar="DIR", help="sweep folder (runs/, table.csv, table.parquet)")
    sw.add_argument("--retry-failed", dest="retry_failed", action="store_true",
                    help="run again the runs that failed (default: keep their failure)")
    _cluster_options(sw)


def _sweep(args) -> int:
    import json

    from grainlab.studies import sweep

    rows = sweep.sweep(args.spec, args.out, retry_failed=args.retry_failed, **_cluster(args))
    counts = sweep.status_counts(rows)
    print(json.dumps({"out": args.out, "runs": len(rows), **counts, "table": f"{args.out}/table.csv"}))
    return 0 if counts["complete"] == len(rows) else 1


def _paper_options(pa: argparse.ArgumentParser) -> None:
    pa.add_argument("figure", nargs="+", metavar="FIG", help="figure names (grainlab paper list); all, spheres or "
                    "polyhedra (the figures of a model); or list")
    pa.add_argument("--out", default=None, metavar="DIR", help="folder of the figures and their runs (runs/ is shared)")
    pa.add_argument("--quick", action="store_true", help="small samples to 1 %% strain (minutes, for tests and demos)")
    pa.add_argument("--lab", metavar="LAB.csv", default=None,
                    help="lab curves of the calibration test to overlay on fig8 and fig17 (axial_strain, q_kPa, ...)")
    pa.add_argument("--preset", default=None, help="sphere parameter set of the sphere runs: paper-spheres (Table 3, "
                    "the default) or toyoura-spheres (calibrated on the DM04 Toyoura reference)")
    _cluster_options(pa)


def _paper(args) -> int:
    import json

    from grainlab.studies import paper

    if args.figure == ["list"]:
        for f in paper.listing():
            print(f"{f['figure']:6} {f['model']:9} Section {f['section']:4} {f['runs']:3} runs ({f['quick_runs']} quick)  "
                  f"{f['caption']}")
        return 0
    if args.out is None:
        raise ValueError("--out: required (the folder of the figures and their runs)")
    figures = paper.run(args.figure, args.out, quick=args.quick, lab=args.lab, preset=args.preset, **_cluster(args))
    for name, f in figures.items():
        print(json.dumps({"figure": name, "png": f"{args.out}/{name}/figure.png", "verdict": f["verdict"],
                          "verdict_text": f["verdict_text"], "failed_runs": f["failed_runs"]}, ensure_ascii=False))
    return 0 if all(f["failed_runs"] == 0 for f in figures.values()) else 1


def _calibrate_options(ca: argparse.ArgumentParser) -> None:
    ca.add_argument("--lab", default=None, metavar="LAB.csv",
                    help="the drained lab test (Section 3.4): axial_strain, q_kPa, volumetric_strain; its state from "
                    "the options below")
    ca.add_argument("--tests", default=None, metavar="SPEC.toml",
                    help="instead of --lab: several lab tests, each a [[runs]] entry with its lab file and state "
                    "(validate's spec format); the objective is the mean of their misfits")
    ca.add_argument("--params", required=True, metavar="P,P", help="contact parameters to fit: emod, kn_ks, mu, mu_r")
    ca.add_argument("--bounds", required=True, metavar="LO:HI,LO:HI", help="one range per parameter, e.g. 0.3:0.9,0:0.6")
    ca.add_argument("--weights", default="q=1,ev=1,p=1", metavar="q=W,ev=W,p=W",
                    help="weights of the misfits of q, of εv (drained tests) and of p′ (undrained tests); default "
                    "q=1,ev=1,p=1")
    ca.add_argument("--maxiter", type=_positive_int("--maxiter", 0), default=10,
                    help="generations after the first, Latin-hypercube one (default 10; 0: that one alone)")
    ca.add_argument("--popsize", type=_positive_int("--popsize"), default=5,
                    help="trials per generation per parameter (default 5; at least 5 trials a generation)")
    ca.add_argument("--optimiser-seed", dest="optimiser_seed", type=int, default=1, help="seed of the optimiser")
    ca.add_argument("--out", required=True, metavar="DIR", help="calibration folder")
    _experiment_options(ca, TRIAXIAL, threads=False)
    _cluster_options(ca)


def _calibrate(args) -> int:
    import json

    from grainlab.studies import calibration
    from grainlab.experiments import config

    params = calibration.parse_params(args.params)
    bounds = calibration.parse_bounds(args.bounds, params)
    weights = calibration.parse_weights(args.weights)
    if (args.lab is None) == (args.tests is None):
        raise ValueError("--lab / --tests: give one of them (one drained lab test, or a spec of several)")
    if args.tests is not None:
        given = [f"--{k.replace('_', '-')}" for k in ("preset", "config", *TRIAXIAL) if getattr(args, k) is not None]
        if given:
            raise ValueError(f"--tests: {given[0]} is set on the command line; set it in the spec ([base] or [[runs]])")
        tests = calibration.spec_tests(args.tests, params, weights)
    else:
        base = _resolved(args, TRIAXIAL)
        if args.axial_strain is None and "axial_strain" not in (config.read_toml(args.config) if args.config else {}):
            base.pop("axial_strain")  # to the lab's largest strain
        tests = calibration.lab_test(args.lab, base, weights)
    info = calibration.calibrate(tests, params, bounds, args.out, weights=weights, maxiter=args.maxiter,
                                 popsize=args.popsize, seed=args.optimiser_seed, **_cluster(args))
    print(json.dumps({"out": args.out, "best": info["best"], "objective": info["best_objective"],
                      "trials": info["trials"], "failed_trials": info["failed_trials"]}))
    return 0


def _validate_options(va: argparse.ArgumentParser) -> None:
    va.add_argument("spec", metavar="SPEC.toml", help="the tests: [base] and [[runs]] with lab = \"FILE.csv\"")
    va.add_argument("--set", dest="contact_set", metavar="PARAMS.toml", default=None,
                    help="contact parameters to use (e.g. a calibration's best.toml)")
    va.add_argument("--out", required=True, metavar="DIR", help="validation folder")
    _cluster_options(va)


def _validate(args) -> int:
    import json

    from grainlab.studies import calibration

    contact = calibration.read_set(args.contact_set) if args.contact_set else None
    info = calibration.validate(args.spec, args.out, contact, **_cluster(args))
    for t in info["tests"]:
        print(json.dumps({k: t.get(k) for k in ("test", "status", "rms_q_kPa", "rms_volumetric_strain",
                                                "peak_q_error_kPa", "error")}, ensure_ascii=False))
    return 0 if info["failed"] == 0 else 1


def _report_options(rp: argparse.ArgumentParser) -> None:
    rp.add_argument("folder", metavar="RUN_OR_SWEEP_DIR", help="a result folder, a sweep folder or a paper folder")
    rp.add_argument("--out", default=None, metavar="FILE.html", help="page to write (default FOLDER/report.html)")


def _html_report(args) -> int:
    import json

    from grainlab.studies import htmlreport

    print(json.dumps({"report": str(htmlreport.write_report(args.folder, args.out))}))
    return 0


COMMANDS = {  # grainlab NAME: what it does, its arguments, its handler (in the order of grainlab --help)
    "bench": Command("time the engine on dense confined sphere packings (one JSON line per N)", _bench_options,
                     _bench),
    "compile": Command("compile the kernels of a body kind into Numba's cache ahead of the first run (one JSON "
                       "line: seconds per kind)", _compile_options, _compile),
    "prepare": Command("prepare a sample by isotropic compaction to a target porosity at p0", _prepare_options,
                       _prepare),
    "triaxial": Command("run a drained or undrained triaxial test into a result folder", _triaxial_options,
                        _triaxial),
    "resume": Command("continue an interrupted or killed triaxial run from its last checkpoint", _resume_options,
                      _resume),
    "import": Command("turn a packing from another code (spheres; polyhedra: --format polyhedra) into a grainlab "
                      "sample", _import_options, _import),
    "export": Command("write a sample file or the state of a run folder in another code's format", _export_options,
                      _export),
    "shape": shape.COMMAND,  # a family: from-outline, show, list (grainlab.cli.shape)
    "sweep": Command("run a grid or list of triaxial runs (a TOML spec) on Dask distributed", _sweep_options, _sweep),
    "paper": Command("rerun figures of the paper (fig6 ... fig22, all) into a folder, or list them", _paper_options,
                     _paper),
    "calibrate": Command("fit contact parameters to one drained lab test, or to several (differential evolution, "
                         "trials run as a sweep)", _calibrate_options, _calibrate),
    "validate": Command("run a parameter set on lab tests (a sweep spec whose runs name their lab files) and report "
                        "each error", _validate_options, _validate),
    "report": Command("write one self-contained HTML page of a run, sweep or paper folder", _report_options,
                      _html_report),
}


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="grainlab", description="DEM simulation of sand in laboratory tests")
    ap.add_argument("--version", action="version", version=f"grainlab {__version__}")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    add_commands(sub, COMMANDS)
    ap.commands = sub.choices
    return ap


def _unknown_arguments(ap, args, extra) -> None:
    """One line for arguments argparse does not know, with the nearest option of the command suggested."""
    import difflib

    sub = ap.commands.get(args.command, ap)
    options = [o for a in sub._actions for o in a.option_strings]
    word = extra[0].split("=", 1)[0]
    if not word.startswith("-"):
        ap.error(f"unexpected argument {word!r} for grainlab {args.command or ''}".rstrip())
    near = difflib.get_close_matches(word, options, n=1)
    usage = " ".join(["grainlab", *([args.command] if args.command else []), "--help"])
    ap.error(f"unknown option {word!r}" + (f"; did you mean {near[0]!r}?" if near else f"; see {usage}"))


def main(argv=None) -> int:
    ap = build_parser()
    args, extra = ap.parse_known_args(argv)
    if extra:
        _unknown_arguments(ap, args, extra)
    if args.command is None:
        ap.print_help()
        return 0
    try:
        return handler(args)(args)
    except ValueError as e:
        sys.stderr.write(f"grainlab: error: {e}\n")
        return 2
    except (SimulationError, RuntimeError) as e:  # a run that diverged or did not converge: diagnosis, no traceback
        sys.stderr.write(f"grainlab: failed: {e}\n")
        return 1
    except OSError as e:  # the disk, not the input (a full disk, a folder removed during the run)
        where = f" ({e.filename})" if e.filename else ""
        sys.stderr.write(f"grainlab: failed: {e.strerror or e}{where}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("grainlab: interrupted\n")
        return 130


def entry() -> None:
    """The console command: :func:`main`, then exit with its status. (A run stopped by a signal used to
    leave here with ``os._exit``: the process died by SIGINT (−2) instead, under load, after a
    KeyboardInterrupt that the signal handler had raised inside numba's code; the handler no longer
    raises there, see :mod:`grainlab.experiments.interrupts`.)"""
    sys.exit(main())


if __name__ == "__main__":
    entry()
