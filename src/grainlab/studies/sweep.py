"""Sweeps: many triaxial runs over a grid or a list of config values and seeds, on Dask distributed.

A spec (TOML) names the runs::

    name = "rev"                    # optional (default: the file's stem)
    preset = "paper-spheres"        # optional
    seeds = [1, 2, 3]               # optional: every run once per seed (the config field ``seed``)
    [base]                          # config fields shared by every run
    porosity = 0.402
    [grid]                          # config fields -> lists of values: every combination
    n = [400, 1000, 2000]
    [[runs]]                        # and/or explicit runs: config fields, plus ``label`` and ``lab``
    p0 = 200e3
    lab = "lab-200.csv"             # a lab CSV (grainlab triaxial --lab), relative to the spec file

The runs are ``runs`` (or one empty run) × grid × seeds. Each run has a folder ``DIR/runs/<id>``,
named by its varied values and a digest of its resolved config: rerunning a spec skips complete runs,
resumes interrupted or killed ones from their checkpoints (:func:`grainlab.experiments.resume`), and
leaves failed ones as they are unless asked to retry them. A failed run is recorded with its error and
stops nothing else; a task lost with its worker is rescheduled by Dask and resumes from its checkpoint.
``DIR/table.csv`` and ``DIR/table.parquet`` (one row per run: id, folder, status, error, varied inputs,
summary figures, wall times) and ``DIR/sweep.json`` are rewritten atomically after every finished run.
"""

from __future__ import annotations

import contextlib
import datetime
import difflib
import fcntl
import hashlib
import io
import itertools
import json
import logging
import math
import numbers
import os
import re
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from grainlab.experiments import config, report
from grainlab.experiments.driver import porosity_reached
from grainlab import experiments
from grainlab.io import results

FORMAT, VERSION = "grainlab-sweep", 1
SPEC_KEYS = ("name", "preset", "seeds", "base", "grid", "runs")
RUN_KEYS = ("label", "lab")  # run entries' fields that are not config fields
CONNECT_TIMEOUT = 10.0  # s to reach a scheduler before giving up

FIGURES = (  # table column: how it is read from summary.json
    ("e0", ("initial", "void_ratio")), ("n_b", ("initial", "porosity")), ("n_c", ("initial", "local_porosity")),
    ("Z0", ("initial", "coordination")), ("A0", ("initial", "fabric_A")), ("p0_kPa", ("initial", "p_kPa")),
    ("peak_q_kPa", ("peak", "q_kPa")), ("peak_axial_strain", ("peak", "axial_strain")),
    ("peak_friction_angle_deg", ("peak", "friction_angle_deg")), ("final_axial_strain", ("final", "axial_strain")),
    ("final_q_kPa", ("final", "q_kPa")), ("final_p_kPa", ("final", "p_kPa")),
    ("final_volumetric_strain", ("final", "volumetric_strain")), ("final_void_ratio", ("final", "void_ratio")),
    ("final_coordination", ("final", "coordination")), ("final_fabric_A", ("final", "fabric_A")),
    ("lab_rms_q_kPa", ("lab", "q_kPa", "rms")), ("lab_rms_volumetric_strain", ("lab", "volumetric_strain", "rms")),
    ("steps", ("steps",)), ("run_wall_clock_s", ("wall_clock_s",)),
)
TAIL = ("grainlab", "task_wall_clock_s", "attempts", "resumes", "worker")
ATTEMPTS = "attempts.jsonl"  # one line per start or resume of the run by a sweep task


@dataclass
class Job:
    """One run of a sweep: its resolved config, folder, lab file and the values that vary."""
    id: str
    folder: Path
    config: dict
    lab: str | None = None
    label: str = ""
    varied: dict = field(default_factory=dict)


def _near(name, allowed):
    near = difflib.get_close_matches(name, allowed, n=1)
    return f"; did you mean {near[0]!r}?" if near else f"; allowed: {', '.join(allowed)}"


def _table(value, where):
    if not isinstance(value, dict):
        raise ValueError(f"{where} = {value!r}: must be a table of config fields")
    return value


def _fields(entry: dict, where: str, extra=()) -> None:
    for k in entry:
        if k not in config.SCHEMA and k not in extra:
            raise ValueError(f"{where}.{k}: unknown field{_near(k, [*config.SCHEMA, *extra])}")


def _local_path(value: str, folder: Path) -> str:
    p = Path(value)
    return str(p if p.is_absolute() else (folder / p).resolve())


def read_spec(path) -> dict:
    """The spec at ``path``, parsed (:func:`expand` checks it): ``ValueError`` if it is not a TOML file."""
    path = Path(path)
    spec = config.load_toml(path, "spec")
    spec.setdefault("name", path.stem)
    spec["folder"] = str(path.resolve().parent)
    return spec


def expand(spec: dict, out) -> list[Job]:
    """The runs of ``spec`` (a dict as :func:`read_spec` returns, or built in Python), each resolved and
    validated as the command line would be; ``ValueError`` for unknown fields, empty grids, a field set
    twice, or a config that cannot run."""
    unknown = [k for k in spec if k not in (*SPEC_KEYS, "folder")]
    if unknown:
        raise ValueError(f"spec: unknown field {unknown[0]!r}{_near(unknown[0], SPEC_KEYS)}")
    name = spec.get("name", "sweep")
    if not isinstance(name, str) or not re.fullmatch(r"[\w.-]+", name):
        raise ValueError(f"spec: name = {name!r}: must be a word of letters, digits, '.', '_' or '-'")
    folder = Path(spec.get("folder", "."))
    base = dict(_table(spec.get("base", {}), "base"))
    _fields(base, "base")
    grid = _table(spec.get("grid", {}), "grid")
    _fields(grid, "grid")
    for k, values in grid.items():
        if not isinstance(values, list):
            raise ValueError(f"grid.{k} = {values!r}: must be a list of values")
        if not values:
            raise ValueError(f"grid.{k} = []: empty; list at least one value")
    entries = spec.get("runs", [{}] if grid or "seeds" in spec else None)
    if entries is None:
        raise ValueError("spec: no runs; give a [grid] of values or a list of [[runs]]")
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"runs = {entries!r}: must be a non-empty list of tables ([[runs]])")
    seeds = spec.get("seeds")
    if seeds is not None:
        if not isinstance(seeds, list) or not seeds:
            raise ValueError(f"seeds = {seeds!r}: must be a non-empty list of integers")
        if "seed" in grid or "seed" in base:
            raise ValueError("seeds: the field seed is also set in [base] or [grid]; set it in one place")
    preset = spec.get("preset")
    combos = [dict(zip(grid, c)) for c in itertools.product(*grid.values())]
    jobs, seen = [], {}
    for i, entry in enumerate(entries):
        where = f"runs[{i}]"
        _fields(_table(entry, where), where, RUN_KEYS)
        twice = set(entry) & (set(grid) | ({"seed"} if seeds else set()))
        if twice:
            k = sorted(twice)[0]
            raise ValueError(f"{where}.{k}: also in [grid]{' or seeds' if k == 'seed' else ''}; set each field in one "
                             "place")
        for combo in combos:
            for seed in seeds or [None]:
                values = {**base, **{k: v for k, v in entry.items() if k not in RUN_KEYS}, **combo}
                if seed is not None:
                    values["seed"] = seed
                for k in ("psd", "shapes"):  # files named relative to the spec (shapes: a comma-separated list)
                    if isinstance(values.get(k), str):
                        names = values[k].split(",") if k == "shapes" else [values[k]]
                        if all((folder / f).is_file() for f in names):
                            values[k] = ",".join(_local_path(f, folder) for f in names)
                varying = {**{k: v for k, v in entry.items() if k not in RUN_KEYS}, **combo}
                if seed is not None:
                    varying["seed"] = seed
                source = f"spec, run {_slug(varying, str(entry.get('label', '')))}"
                cfg = experiments.check_inputs(config.resolve(preset, None, values, source=source))
                lab = entry.get("lab")
                if lab is not None:
                    if not isinstance(lab, str):
                        raise ValueError(f"{where}.lab = {lab!r}: must be the path of a lab CSV file")
                    lab = _local_path(lab, folder)
                    report.read_lab(lab)  # columns checked before anything runs
                job = make_job(cfg, out, lab, str(entry.get("label", "")), varying)
                if job.id in seen:
                    raise ValueError(f"{source}: the same run as {seen[job.id]} (same config and lab file; a value "
                                     "listed twice?)")
                seen[job.id] = source[len("spec, "):]
                jobs.append(job)
    return jobs


# parameters added after run digests were first written: left out of the digest at their default, so that the
# complete runs of earlier versions keep their digests and are still found
LATER_PARAMS = {"deposition_weight": config.SCHEMA["deposition_weight"].default}


def run_id(cfg: dict, lab: str | None = None) -> str:
    """Digest of what a run's result depends on: its resolved config (not how often it checkpoints) and lab file."""
    key = {k: v for k, v in sorted(cfg.items())
           if k != "checkpoint_every" and not (k in LATER_PARAMS and v == LATER_PARAMS[k])}
    text = json.dumps({"config": key, "lab": lab}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def _slug(varied: dict, label: str) -> str:
    text = label or "_".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in varied.items())
    return re.sub(r"[^\w.=+-]+", "-", text)[:80].strip("-") or "run"


def make_job(cfg: dict, out, lab: str | None = None, label: str = "", varied: dict | None = None) -> Job:
    """A :class:`Job` for resolved ``cfg`` in sweep folder ``out``."""
    varied = dict(varied or {})
    digest = run_id(cfg, lab)
    runs = Path(out).resolve() / "runs"  # absolute: workers elsewhere do not share this working folder
    existing = sorted(runs.glob(f"*-{digest}")) if runs.is_dir() else []  # the same run named by another spec
    folder = existing[0] if existing else runs / f"{_slug(varied, label)}-{digest}"
    return Job(id=digest, folder=folder, config=cfg, lab=lab, label=label, varied=varied)


# -- one run, on a worker ----------------------------------------------------------------------------
def _read_summary(folder: Path):
    try:
        return json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def _outdated(summary: dict | None) -> bool:
    """A complete run of a grainlab before 0.11 (whose summary lists no ``preparation.settled``) that started
    away from its porosity: the sample it prepared settled once the test's friction was restored. grainlab
    0.11 holds the porosity with the test's friction, so the run is redone."""
    prepared = summary.get("preparation") if summary else None  # None: a run on a stored sample
    if not isinstance(prepared, dict) or "settled" in prepared or summary.get("status") != "complete":
        return False
    try:
        return porosity_reached(summary["inputs"], summary["initial"]) is not None
    except (KeyError, TypeError):
        return False


def _reusable_summary(folder: Path):
    """The run's summary, or None if it is missing, unreadable or :func:`_outdated`."""
    summary = _read_summary(folder)
    return None if _outdated(summary) else summary


def _dig(d, keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    if isinstance(d, bool) or not isinstance(d, (numbers.Real, str)):
        return None
    return d if isinstance(d, str) else int(d) if isinstance(d, numbers.Integral) else float(d)


def row_of(job: Job, summary: dict | None, error: str = "", task_s: float | None = None, worker: str = "") -> dict:
    """The table row of ``job`` from its summary (None: not run yet)."""
    status = "pending" if summary is None else summary.get("status", "pending")
    if status == "running":  # a summary is only written at the end; "running" is a killed writer's
        status = "interrupted"
    if not error and status in ("failed", "interrupted"):
        error = str(summary.get("reason", ""))
    row = {"run": job.id, "folder": str(Path("runs") / job.folder.name), "status": status, "error": error,
           "label": job.label, **job.varied}
    for name, keys in FIGURES:
        row[name] = _dig(summary, keys) if summary else None
    attempts = job.folder / ATTEMPTS
    row.update(grainlab=summary.get("grainlab") if summary else None, task_wall_clock_s=task_s, attempts=len(attempts.read_text().splitlines()) if attempts.is_file() else 0,
               resumes=len(summary.get("resumes", [])) if summary else 0, worker=worker)
    return row


def execute(job: Job, threads: int = 1, retry_failed: bool = False) -> dict:
    """Run (or resume, or skip) ``job`` and return its table row; never raises for a run's own failure."""
    import numba

    t0 = time.perf_counter()
    worker = ""
    with contextlib.suppress(ImportError, ValueError):
        from distributed import get_worker

        worker = get_worker().address
    try:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        folder = job.folder
        summary = _read_summary(folder)
        outdated = _outdated(summary)
        status = summary.get("status") if summary and not outdated else None
        if status == "complete" or (status == "failed" and not retry_failed):
            return row_of(job, summary, worker=worker)
        folder.mkdir(parents=True, exist_ok=True)
        resumable = (folder / "run.json").is_file() and status != "failed" and not outdated
        with open(folder / ATTEMPTS, "a") as f:
            f.write(json.dumps({"worker": worker, "pid": os.getpid(), "resume": resumable,
                                "time": datetime.datetime.now().isoformat(timespec="seconds")}) + "\n")
        summary = None
        if resumable:
            try:
                summary = experiments.resume(folder, progress=False)
            except ValueError as e:
                if "in use by another" in str(e):  # a task still running elsewhere (a cancelled one, a lost worker)
                    return row_of(job, {"status": "interrupted"}, error=f"{e}; run the sweep again when it ends",
                                  task_s=time.perf_counter() - t0, worker=worker)
                failed = _read_summary(folder)
                if failed and failed.get("status") == "failed":  # the resumed run failed: keep that failure
                    return row_of(job, failed, error=str(e), task_s=time.perf_counter() - t0, worker=worker)
                # otherwise not resumable (started by another grainlab, a damaged record): start it again
        if summary is None:
            summary = experiments.run_triaxial(job.config, folder, overwrite=True, progress=False, lab=job.lab)
        return row_of(job, summary, task_s=time.perf_counter() - t0, worker=worker)
    except Exception as e:  # noqa: BLE001 - fault isolation: any error becomes this run's failure
        return failed_row(job, e, time.perf_counter() - t0, worker)


def failed_row(job: Job, error: BaseException, task_s=None, worker: str = "") -> dict:
    """The row of a run whose task raised ``error`` (its folder's summary, if any, for the figures)."""
    return row_of(job, _read_summary(job.folder) or {"status": "failed"}, error=f"{type(error).__name__}: {error}",
                  task_s=task_s, worker=worker) | {"status": "failed"}


# -- the sweep, on the client ------------------------------------------------------------------------
def _columns(rows: list[dict]) -> list[str]:
    cols = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    tail = [c for c in [n for n, _ in FIGURES] + list(TAIL) if c in cols]
    return [c for c in cols if c not in tail] + tail


def write_table(out: Path, rows: list[dict]) -> None:
    """``table.csv`` and ``table.parquet`` of ``rows``, each written atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = _columns(rows)
    results.write_csv(out / "table.csv", cols, [[r.get(c) for c in cols] for r in rows])
    arrays = {}
    for c in cols:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays[c] = values
    buf = io.BytesIO()
    pq.write_table(pa.table(arrays), buf)
    results.write_atomic(out / "table.parquet", buf.getvalue())


def _previous_rows(out: Path) -> dict:
    """The rows of the folder's table from earlier sweeps (typed, from the Parquet copy), by run id."""
    import pyarrow.parquet as pq

    path = out / "table.parquet"
    try:
        return {r["run"]: r for r in pq.read_table(path).to_pylist()} if path.is_file() else {}
    except Exception:  # noqa: BLE001 - a damaged table: rebuilt from this sweep's runs
        return {}


def read_table(out) -> list[dict]:
    """The rows of a sweep's ``table.csv`` (values as strings, empty for none)."""
    return results.read_csv_rows(Path(out) / "table.csv", "table")


def _check_scheduler(address: str) -> str:
    if not re.fullmatch(r"(tcp|tls|inproc|ucx)://[^\s/]+", address) and not re.fullmatch(r"[\w.-]+:\d+", address):
        raise ValueError(f"--scheduler = {address!r}: must be a scheduler address such as tcp://HOST:8786")
    return address if "://" in address else f"tcp://{address}"


class Sweeper:
    """A Dask client (a :class:`distributed.LocalCluster` of ``workers`` processes by default, or the
    scheduler at ``scheduler``) that runs lists of :class:`Job` into a sweep folder."""

    def __init__(self, out, scheduler: str | None = None, workers: int | None = None, threads_per_run: int = 1,
                 client=None, progress: bool | None = None, timeout: float = CONNECT_TIMEOUT,
                 dashboard: str = ":8787"):
        self.out = Path(out).resolve()
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {str(out)!r}: exists and is not a folder")
        self.threads = int(threads_per_run)
        if self.threads < 1:
            raise ValueError(f"--threads-per-run = {threads_per_run!r}: must be an integer >= 1")
        if workers is not None and int(workers) < 1:
            raise ValueError(f"--workers = {workers!r}: must be an integer >= 1")
        self.scheduler = None if scheduler is None else _check_scheduler(scheduler)
        self.workers = workers
        self.client, self._own = client, client is None
        self.progress, self.timeout, self.dashboard = progress, timeout, dashboard
        self.cluster = None
        self._lock = None
        self.previous = {}  # the table's rows from earlier sweeps into the folder
        self.jobs, self.rows = {}, {}  # every job run by this sweeper, and its row (the table holds them all)

    def __enter__(self):
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.out / ".sweep.lock", "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise ValueError(f"--out {str(self.out)!r}: a sweep is already running in this folder") from None
        self.previous = _previous_rows(self.out)
        return self

    def __exit__(self, *exc):
        if self._own and self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close()
        self._lock.close()

    def connect(self):
        """The Dask client, started on first use (a sweep with nothing left to do starts no cluster)."""
        if self.client is None:
            self.client = self._connect()
        return self.client

    def _connect(self):
        from distributed import Client, LocalCluster

        if self.scheduler is not None:
            try:
                return Client(self.scheduler, timeout=self.timeout)
            except (OSError, TimeoutError) as e:
                raise ValueError(f"--scheduler = {self.scheduler!r}: no Dask scheduler reached within "
                                 f"{self.timeout:g} s ({type(e).__name__})") from None
        n = self.workers or max(1, (os.cpu_count() or 1) // self.threads)
        self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                    dashboard_address=self.dashboard, silence_logs=logging.ERROR)
        return Client(self.cluster)

    @property
    def n_workers(self) -> int:
        return len(self.connect().scheduler_info().get("workers", {}))

    def run(self, jobs: list[Job], name: str = "sweep", retry_failed: bool = False,
            spec_text: str | None = None) -> list[dict]:
        """Run ``jobs`` (complete ones skipped), keeping table and sweep.json current; returns the rows."""
        from distributed import as_completed
        from tqdm import tqdm

        t0 = time.time()
        started = datetime.datetime.now().isoformat(timespec="seconds")
        if spec_text is not None:
            results.write_atomic(self.out / "spec.toml", spec_text.encode())
        rows = self.rows
        for j in jobs:
            self.jobs.setdefault(j.id, j)
            rows[j.id] = row_of(j, _reusable_summary(j.folder))
        todo = list({j.id: j for j in jobs if not (rows[j.id]["status"] == "complete"
                                                   or (rows[j.id]["status"] == "failed" and not retry_failed))}.values())
        varied = sorted({k for j in self.jobs.values() for k in j.varied})
        info = {"format": FORMAT, "version": VERSION, "name": name, "runs": len(self.jobs), "varied": varied,
                "scheduler": None, "dashboard": None, "workers": 0, "threads_per_run": self.threads,
                "started": started, "finished": None}
        if todo:
            client = self.connect()
            info.update(scheduler=client.scheduler.address, dashboard=client.dashboard_link, workers=self.n_workers)

        def save(final=False):  # the table lists every run of the folder, this sweep's last
            table = [r for i, r in self.previous.items() if i not in self.jobs] + [rows[i] for i in self.jobs]
            write_table(self.out, table)
            counts = status_counts(table)
            info.update(runs=len(table), counts=counts, wall_clock_s=time.time() - t0,
                        finished=datetime.datetime.now().isoformat(timespec="seconds") if final else None)
            results.write_json(self.out / "sweep.json", info)

        save()
        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=name, unit="run", file=sys.stderr,
                   disable=None if self.progress is None else not self.progress)
        if not todo:
            bar.close()
            save(final=True)
            return [rows[j.id] for j in jobs]
        tqdm.write(f"grainlab sweep {name}: {len(todo)} of {len(jobs)} runs to do on {info['workers']} workers; "
                   f"dashboard {info['dashboard']}", file=sys.stderr)
        tag = uuid.uuid4().hex[:6]
        futures = {self.client.submit(execute, j, self.threads, retry_failed, key=f"grainlab-{j.id}-{tag}",
                                      pure=False): j for j in todo}
        ours = {f.key for f in futures}
        done = as_completed(futures)
        try:
            while not done.is_empty():
                batch = done.next_batch(block=False)
                for f in batch:
                    job = futures[f]
                    try:
                        rows[job.id] = f.result()
                    except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: the task's workers kept dying
                        rows[job.id] = failed_row(job, e)
                    bar.update(1)
                if batch:
                    save()
                    if bar.disable:  # no terminal (a log file, a batch job): one line per finished run
                        sys.stderr.write(_progress_line(name, rows, len(todo) - done.count(), len(todo),
                                                        time.time() - t0) + "\n")
                else:
                    time.sleep(0.5)
                running = sum(k in ours for keys in self.client.processing().values() for k in keys)
                failed = sum(r["status"] == "failed" for r in rows.values())
                bar.set_postfix_str(f"running {running}, failed {failed}", refresh=True)
        finally:
            bar.close()
            for f, job in futures.items():
                if not f.done():
                    f.cancel()  # a task already running on an external cluster's worker finishes there
                    if (job.folder / "run.json").is_file() and rows[job.id]["status"] != "failed":
                        rows[job.id] |= {"status": "interrupted", "error": "the sweep stopped before this run "
                                                                          "finished; run the sweep again to resume it"}
            save(final=True)
        return [rows[j.id] for j in jobs]


STATUSES = ("complete", "failed", "interrupted", "pending")


def status_counts(rows) -> dict:
    """How many of ``rows`` have each status."""
    rows = list(rows)
    return {s: sum(r["status"] == s for r in rows) for s in STATUSES}


def _progress_line(name: str, rows: dict, finished: int, todo: int, elapsed: float) -> str:
    counts = status_counts(rows.values())
    eta = elapsed / finished * (todo - finished) if finished else math.nan
    left = "?" if not math.isfinite(eta) else str(datetime.timedelta(seconds=round(eta)))
    return (f"grainlab sweep {name}: {counts['complete']} complete, {counts['failed']} failed, "
            f"{todo - finished} to go; ETA {left}")


def sweep(spec_path, out, scheduler=None, workers=None, threads_per_run: int = 1, retry_failed: bool = False,
          progress: bool | None = None, timeout: float = CONNECT_TIMEOUT, client=None) -> list[dict]:
    """``grainlab sweep``: run the spec at ``spec_path`` into folder ``out``; returns the table rows."""
    spec = read_spec(spec_path)
    out = Path(out)
    jobs = expand(spec, out)
    with Sweeper(out, scheduler, workers, threads_per_run, client=client, progress=progress, timeout=timeout) as sw:
        return sw.run(jobs, name=spec["name"], retry_failed=retry_failed, spec_text=Path(spec_path).read_text())


__all__ = ["Job", "Sweeper", "execute", "expand", "make_job", "read_spec", "read_table", "row_of", "run_id", "sweep",
           "write_table"]
