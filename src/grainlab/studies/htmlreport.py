"""One self-contained HTML page for a run folder or a sweep folder (``grainlab report FOLDER``).

The page opens from disk in any browser, with no server and no network: the CSS is inline, every image
is a base64 ``data:image/png`` URI and the only links are relative ones to other report pages. A sweep
page links to a page for each of its runs, written alongside it. Every value shown is HTML-escaped.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from pathlib import Path
from urllib.parse import quote

import numpy as np

from grainlab.experiments.report import read_history
from grainlab.io.results import read_csv_rows, write_atomic

CSS = """body{font-family:system-ui,sans-serif;max-width:72em;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.5em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}th,td{border:1px solid #ccc;padding:.15em .5em}
th{background:#eee;text-align:left}td{font-variant-numeric:tabular-nums}img{max-width:100%}
.note{background:#fff6d8;border-left:4px solid #e0b000;padding:.4em .8em}.plots img{max-width:48%}
pre{white-space:pre-wrap;background:#f6f6f6;padding:.4em}details{margin:.5em 0}"""

PLOTS = ("q_axial_strain.png", "volumetric_axial_strain.png", "stress_path.png", "void_ratio_log_p.png",
         "excess_pore_pressure.png", "sample.png")  # the fabric plot has its own section
INITIAL = (("e0", "void_ratio"), ("n_b (box porosity, Eq. 14)", "porosity"),
           ("n_c (local porosity, Eq. 15)", "local_porosity"), ("Z (coordination)", "coordination"),
           ("mechanical Z", "mechanical_coordination"), ("A (fabric anisotropy)", "fabric_A"),
           ("p (kPa)", "p_kPa"), ("bodies", "n_bodies"), ("dt (s)", "dt"))


class _Html(str):
    """Markup that is already escaped."""


def write_report(folder, out=None) -> Path:
    """Write the report page of run or sweep ``folder`` to ``out`` (default ``folder/report.html``) and
    return its path; for a sweep, also each run's own page. ``ValueError`` on a bad folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"report {str(folder)!r}: not a folder")
    out = folder / "report.html" if out is None else Path(out)
    if not out.parent.is_dir():
        raise ValueError(f"report {str(folder)!r}: cannot write {str(out)!r} (no such folder)")
    if (folder / "sweep.json").is_file():
        title, body = _sweep(folder, out)
    elif (folder / "run.json").is_file():
        title, body = _run(folder)
    elif (folder / "figure.json").is_file():
        title, body = f"grainlab figure {folder.name}", ""
    else:
        raise ValueError(f"report {str(folder)!r}: neither a run folder (run.json) nor a sweep folder (sweep.json)")
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{_e(title)}</title>"
            f"<style>{CSS}</style></head><body>\n{_extras(folder)}{body}\n</body></html>\n")
    write_atomic(out, page.encode())
    return out


# -- small pieces -------------------------------------------------------------------------------------
def _e(value) -> str:
    return html.escape(str(value))


def _fmt(v) -> str:
    """A value as short text: 4 significant digits for floats, JSON for lists and dicts, '—' for None."""
    if v is None or v == "":
        return "—"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if abs(v) < 1e4:
            return f"{v:.4g}"
        return f"{v:.0f}" if abs(v) < 1e10 else f"{v:.3e}"
    if isinstance(v, (dict, list)):
        return json.dumps(v)
    return str(v)


def _num(text: str) -> str:
    """A CSV cell: numbers formatted as :func:`_fmt` does, other text as it is."""
    try:
        return _fmt(float(text)) if text not in ("", None) else "—"
    except ValueError:
        return text


def _cell(v) -> str:
    return v if isinstance(v, _Html) else _e(_fmt(v))


def _table(header, rows, attrs="") -> str:
    head = f"<thead><tr>{''.join(f'<th>{_cell(h)}</th>' for h in header)}</tr></thead>" if header else ""
    body = "".join(f"<tr>{''.join(f'<td>{_cell(c)}</td>' for c in r)}</tr>" for r in rows)
    return f"<table{attrs}>{head}<tbody>{body}</tbody></table>"


def _kv(pairs) -> str:
    """A two-column table of (name, value); empty when there are no pairs."""
    rows = [(_Html(f"<b>{_e(k)}</b>"), v) for k, v in pairs]
    return _table(None, rows) if rows else ""


def _section(title, content) -> str:
    return f"<h2>{_e(title)}</h2>\n{content}\n" if content else ""


def _note(text) -> str:
    return f"<p class=\"note\">{_e(text)}</p>"


def _img(data: bytes, alt: str) -> str:
    return f"<img alt=\"{_e(alt)}\" src=\"data:image/png;base64,{base64.b64encode(data).decode()}\">"


def _json(folder: Path, name: str) -> dict:
    try:
        value = json.loads((folder / name).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"report {str(folder)!r}: {name} is not readable JSON ({e})") from None
    if not isinstance(value, dict):
        raise ValueError(f"report {str(folder)!r}: {name} is not a JSON object")
    return value


def _history(folder: Path):
    """history.csv as (header, rows of strings); empty when the file is missing."""
    path = folder / "history.csv"
    rows = read_csv_rows(path, f"report {str(folder)!r}: history") if path.is_file() else []
    return (list(rows[0]) if rows else []), rows


def _figure_png(draw) -> bytes:
    """PNG bytes of a matplotlib figure drawn by ``draw(plt)`` (Agg backend)."""
    from grainlab.experiments.report import png_bytes, pyplot  # matplotlib only when a figure is drawn

    return png_bytes(draw(pyplot()), dpi=100)


# -- a run --------------------------------------------------------------------------------------------
def _run(folder: Path):
    run = _json(folder, "run.json")
    has_summary = (folder / "summary.json").is_file()
    s = _json(folder, "summary.json") if has_summary else {}
    status = s.get("status", "running or stopped (no summary.json)")
    header, rows = _history(folder)
    parts = [f"<h1>Run {_e(folder.name)}: {_e(status)}</h1>"]
    if (folder.parent.parent / "sweep.json").is_file():
        parts.append(f"<p>Part of sweep <a href=\"../../report.html\">{_e(folder.parent.parent.name)}</a></p>")
    if not has_summary:
        parts.append(_note(f"No summary.json: the run is still running, or was killed before it finished "
                           f"(continue with: grainlab resume {folder}). Shown: what the folder holds so far "
                           f"({len(rows)} history rows)."))
    elif s.get("reason"):
        parts.append(_note(f"{status}: {s['reason']}"))
    parts.append(_section("Inputs", _kv((s.get("inputs") or run.get("config") or {}).items())))

    init = s.get("initial", {})
    prep = s.get("preparation") or ({"sample": s["sample"].get("file")} if isinstance(s.get("sample"), dict) else {})
    parts.append(_section("Initial state (after consolidation)",
                          _kv((label, init[k]) for label, k in INITIAL if k in init)
                          + _kv(("preparation: " + k, v) for k, v in prep.items())))
    peak = dict(s.get("peak", {}))
    if "max_dilatancy" in s:
        peak["max dilatancy"] = s["max_dilatancy"]
    parts.append(_section("Peak", _kv(peak.items())))
    parts.append(_section("Final", _kv(s.get("final", {}).items())))
    parts.append(_section("Lab comparison", _lab(s.get("lab"), run.get("lab"))))

    fabric = [(f"{k} {when}", d[k]) for when, d in (("initial", init), ("final", s.get("final", {})))
              for k in ("coordination", "mechanical_coordination", "fabric_A") if k in d]
    plot = folder / "fabric_axial_strain.png"
    img = f"<div class=\"plots\">{_img(plot.read_bytes(), plot.name)}</div>" if plot.is_file() else ""
    parts.append(_section("Fabric", _kv(fabric) + img))

    steps, wall = s.get("steps"), s.get("wall_clock_s")
    all_steps = (steps or 0) + (s.get("preparation") or {}).get("steps", 0)
    times = [("wall clock (s)", wall), ("loading steps", steps),
             ("µs per step (wall clock ÷ loading + preparation steps)",
              1e6 * wall / all_steps if wall and all_steps else None),
             ("preparation compactions", (s.get("preparation") or {}).get("compactions")),
             ("preparation steps", (s.get("preparation") or {}).get("steps")),
             ("history rows", s.get("rows", len(rows))), ("checkpoints", s.get("checkpoints")),
             ("resumes", len(s.get("resumes") or []))]
    parts.append(_section("Run times", _kv(times)))
    env = dict(s.get("environment") or run.get("environment") or {})
    if "threading_layer" in s:
        env["threading layer"] = s["threading_layer"]
    parts.append(_section("Environment", _kv(env.items())))

    pngs = [folder / p for p in PLOTS] + sorted(p for p in folder.glob("*.png") if p.name not in PLOTS
                                                and p.name != plot.name)
    imgs = "".join(_img(p.read_bytes(), p.name) for p in pngs if p.is_file())
    parts.append(_section("Plots", f"<div class=\"plots\">{imgs}</div>" if imgs else "<p>No plots yet.</p>"))
    table = _table(header, [[_num(r[c]) for c in header] for r in rows])
    parts.append(_section("History", f"<details><summary>history.csv: {len(rows)} rows</summary>{table}</details>"
                          if rows else "<p>No history.csv yet.</p>"))
    return f"{folder.name}: {status}", "".join(parts)


def _lab(lab, lab_file) -> str:
    """The table of the model against the lab curves (summary['lab']), with a note on the plots."""
    if not isinstance(lab, dict):
        return ""
    rows = []
    for curve, c in lab.items():
        if not isinstance(c, dict):
            continue
        end, peak = c.get("end", {}), c.get("peak", {})
        rows.append((curve, c.get("rms"), end.get("axial_strain"), end.get("model"), end.get("lab"),
                     end.get("error"), peak.get("model"), peak.get("model_axial_strain"), peak.get("lab"),
                     peak.get("lab_axial_strain"), peak.get("error"), peak.get("relative_error")))
    header = ("curve", "RMS difference", "end εa", "end model", "end lab", "end error", "peak model",
              "at εa", "peak lab", "at εa", "peak error", "relative error")
    shown = lab_file or lab.get("file")
    note = (f"The plots below overlay the lab curves of {shown}." if lab_file and Path(lab_file).is_file()
            else f"Lab file: {shown} (no longer at that path)")
    return _note(note) + _table(header, rows)


# -- a sweep ------------------------------------------------------------------------------------------
def _sweep(folder: Path, out: Path):
    sweep = _json(folder, "sweep.json")
    table = folder / "table.csv"
    rows = read_csv_rows(table, f"report {str(folder)!r}: sweep table") if table.is_file() else []
    columns = list(rows[0]) if rows else []
    varied = [v for v in sweep.get("varied", []) if v in columns]
    counts = sweep.get("counts", {})
    name = sweep.get("name", folder.name)
    finished = sweep.get("finished") or "not finished"
    parts = [f"<h1>Sweep {_e(name)}: {_e(', '.join(f'{n} {k}' for k, n in counts.items()))}</h1>",
             _kv([("runs", sweep.get("runs")), *[(k, n) for k, n in counts.items()],
                  ("wall clock (s)", sweep.get("wall_clock_s")), ("scheduler", sweep.get("scheduler")),
                  ("workers", sweep.get("workers")), ("varied", ", ".join(sweep.get("varied", []))),
                  ("started", sweep.get("started")), ("finished", finished)])]
    if not table.is_file():
        parts.append(_note("No table.csv yet."))

    # each run's own page, linked from the table
    cells, notes = [], []
    for r in rows:
        run_dir = folder / r["folder"] if r.get("folder") else None
        link = r.get("run", "")
        if run_dir is not None and (run_dir / "run.json").is_file():
            try:
                page = write_report(run_dir)
                href = quote(Path(os.path.relpath(page, out.parent)).as_posix())
                link = _Html(f"<a href=\"{_e(href)}\">{_e(r.get('run', r['folder']))}</a>")
            except ValueError as e:
                notes.append(str(e))
        # the error's first line here, the whole of it under "Failed runs"
        cells.append([link if c == "run" else r[c].splitlines()[0] if c == "error" and r[c] else _num(r[c])
                      for c in columns])
    parts.append(_section("Runs", _table(columns, cells, " id=\"runs\"") + "".join(map(_note, notes))))

    failed = [r for r in rows if r.get("status") == "failed" or r.get("error")]
    parts.append(_section("Failed runs", "".join(
        f"<h3>{_e(r.get('run', ''))} ({_e(r.get('status', ''))})</h3><pre>{_e(r.get('error') or '—')}</pre>"
        for r in failed)))

    curves, skipped = [], []
    for r in rows:
        if r.get("status") == "complete" and r.get("folder"):
            try:
                col = read_history(folder / r["folder"]) or {}
            except ValueError as e:
                skipped.append(str(e))
                continue
            if "axial_strain" in col:
                label = ", ".join(f"{v}={r[v]}" for v in varied) or r.get("label") or r.get("run", r["folder"])
                curves.append((label, col))
    if curves:
        parts.append(_section("Overview (complete runs)", _img(_figure_png(lambda plt: _overview(plt, curves)),
                                                               "q and volumetric strain against axial strain")
                              + "".join(map(_note, skipped))))
    times = [(r.get("run", ""), _wall_clock(folder, r)) for r in rows]
    times = [(n, t) for n, t in times if t is not None]
    if times:
        parts.append(_section("Run times", _img(_figure_png(lambda plt: _run_times(plt, times)),
                                                "run wall clock per run")))
    return f"sweep {name}", "".join(parts)


def _wall_clock(folder: Path, row: dict):
    """A run's wall clock (s): the table's ``run_wall_clock_s``, else its summary.json's, else None."""
    try:
        return float(row["run_wall_clock_s"])
    except (KeyError, ValueError, TypeError):
        pass
    path = folder / row.get("folder", "") / "summary.json"
    try:
        return float(json.loads(path.read_text())["wall_clock_s"]) if row.get("folder") else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _overview(plt, curves):
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, col in curves:
        a.plot(col["axial_strain"], col.get("q_kPa", np.nan * col["axial_strain"]), label=label)
        b.plot(col["axial_strain"], col.get("volumetric_strain", np.nan * col["axial_strain"]), label=label)
    a.set(xlabel="axial strain εa (-)", ylabel="deviator q (kPa)")
    b.set(xlabel="axial strain εa (-)", ylabel="volumetric strain εv (-, contraction > 0)")
    if len(curves) <= 20:
        a.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _run_times(plt, times):
    fig, ax = plt.subplots(figsize=(max(5.0, 0.35 * len(times) + 2), 3.5))
    ax.bar(range(len(times)), [t for _, t in times])
    ax.set_xticks(range(len(times)), [n for n, _ in times], rotation=60, ha="right", fontsize=7)
    ax.set(ylabel="run wall clock (s)")
    fig.tight_layout()
    return fig


# -- a paper figure or a calibration in the folder ----------------------------------------------------
FIGURE_KEYS = ("figure", "caption", "section", "model", "statement", "quick", "grainlab", "runs", "failed_runs",
               "files", "verdict", "verdict_text")  # figure.json (grainlab.studies.paper); the rest is what was measured


def _figure(folder: Path) -> str:
    f = _json(folder, "figure.json")
    png, data = folder / "figure.png", folder / "data.csv"
    rows = read_csv_rows(data, f"report {str(folder)!r}: figure data") if data.is_file() else []
    measured = {k: v for k, v in f.items() if k not in FIGURE_KEYS}
    runs = [[r.get("label", ""), r.get("status", ""), r.get("error", "")] for r in f.get("runs", [])]
    return (f"<h2>Paper figure {_e(f.get('figure', ''))} (Section {_e(f.get('section', ''))}): "
            f"{_e(f.get('caption', ''))}</h2><blockquote>The paper: {_e(f.get('statement', ''))}</blockquote>"
            + _kv([("verdict", f.get("verdict")), ("", f.get("verdict_text")), ("quick mode", f.get("quick"))])
            + (_img(png.read_bytes(), png.name) if png.is_file() else "")
            + (f"<details><summary>measured</summary><pre>{_e(json.dumps(measured, indent=1))}</pre></details>"
               if measured else "")
            + (_table(["run", "status", "error"], runs) if runs else "")
            + (f"<details><summary>data.csv: {len(rows)} rows</summary>"
               f"{_table(list(rows[0]), [[_num(v) for v in r.values()] for r in rows])}</details>" if rows else ""))


def _extras(folder: Path) -> str:
    parts = []
    figures = [folder] if (folder / "figure.json").is_file() else []
    figures += sorted(p.parent for p in folder.glob("*/figure.json"))  # the figures of a grainlab paper folder
    parts += [_figure(f) for f in figures]
    if (folder / "calibration.json").is_file():
        c = _json(folder, "calibration.json")
        scalars = []  # top-level values, tables one level down (best set, test, optimiser), short lists
        for k, v in c.items():
            if isinstance(v, dict):
                scalars += [(f"{k}: {k2}", v2) for k2, v2 in v.items() if not isinstance(v2, (dict, list))]
            elif isinstance(v, list):
                if len(v) <= 12 and all(not isinstance(x, (dict, list)) for x in v):
                    scalars.append((k, ", ".join(_fmt(x) for x in v)))
            else:
                scalars.append((k, v))
        pngs = sorted(p for p in folder.glob("*.png") if p.name != "figure.png")
        parts.append(_section("Calibration", _kv(scalars) + "".join(_img(p.read_bytes(), p.name) for p in pngs)))
    return "".join(parts)
