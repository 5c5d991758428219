"""One self-contained HTML page for a run folder or a sweep folder (``grainlab report FOLDER``).

The page opens from disk in any browser, with no server and no network: the CSS is inline, every image
is a base64 ``data:image/png`` URI and the only links are relative ones to other report pages. A sweep
page links to a page for each of its runs, written alongside it. Every value shown is HTML-escaped.

A run's page opens with its results (e0, the peaks of q and φ′ with the axial strains at which they
occur, εv at the end), then its curves (q–εa, εv–εa, q–p′), the details, and its inputs last. Values are
shown in the field's units (:func:`unit`): stresses in kPa (Emod in MPa), strains in %, angles in °,
lengths in mm; the files keep SI (and the ``_kPa``, ``_deg`` columns), so the tables show the files'
key names with converted values.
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

from grainlab.experiments.report import PLOTS as RUN_PLOTS, history_rows, read_history, read_lab
from grainlab.io.results import read_csv_rows, write_atomic
from grainlab.lab.triaxial import COLUMNS, History

CSS = """body{font-family:system-ui,sans-serif;max-width:72em;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.5em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}th,td{border:1px solid #ccc;padding:.15em .5em}
th{background:#eee;text-align:left}td{font-variant-numeric:tabular-nums}img{max-width:100%}
.note{background:#fff6d8;border-left:4px solid #e0b000;padding:.4em .8em}.plots img{max-width:48%}
pre{white-space:pre-wrap;background:#f6f6f6;padding:.4em}details{margin:.5em 0}
.cards{display:flex;flex-wrap:wrap;gap:.7em;margin:.6em 0}
.card{border:1px solid #ccc;border-radius:6px;padding:.5em 1em;min-width:11em;background:#fafafa}
.card .what{font-size:.85em;color:#555}.card .value{font-size:1.6em;font-weight:600;font-variant-numeric:tabular-nums}
.card .at{font-size:.85em;color:#555}.test{color:#555}"""

NBSP = "\u00a0"
UNITS = {  # a key: (factor from the stored value, unit shown); the rest by :data:`SUFFIXES` and :data:`PERCENT`
    "emod": (1e-6, "MPa"), "p0": (1e-3, "kPa"), "density": (1.0, "kg/m³"), "record_every": (100.0, "%"),
    "checkpoint_every": (1.0, "s"), "dt": (1.0, "s"), "rms_q": (1.0, "kPa"), "rms_ev": (100.0, "%")}
SUFFIXES = (("_per_s", 1.0, "1/s"), ("_kPa", 1.0, "kPa"), ("_deg", 1.0, "°"), ("_mm", 1.0, "mm"),
            ("_m", 1e3, "mm"), ("_s", 1.0, "s"))
PERCENT = ("axial_strain", "volumetric_strain", "relative")  # strains (fractions) and relative errors, in %
INITIAL = (("e0", "void_ratio"), ("n_b (box porosity, Eq. 14)", "porosity"),
           ("n_c (local porosity, Eq. 15)", "local_porosity"), ("Z (coordination)", "coordination"),
           ("mechanical Z", "mechanical_coordination"), ("A (fabric anisotropy)", "fabric_A"),
           ("p′ (mean effective stress)", "p_kPa"), ("bodies", "n_bodies"), ("dt (time step)", "dt"))
EA = "axial strain εa (%)"
CURVES = (("axial_strain", ("q_kPa",), EA, "deviatoric stress q (kPa)"),  # x, y columns, x label, y label
          ("axial_strain", ("volumetric_strain",), EA, "volumetric strain εv (%, contraction > 0)"),
          ("p_kPa", ("q_kPa",), "mean effective stress p′ (kPa)", "deviatoric stress q (kPa)"))
MORE_CURVES = (("p_kPa", ("void_ratio",), "mean effective stress p′ (kPa, log)", "void ratio e"),
               ("axial_strain", ("coordination", "mechanical_coordination"), EA, "coordination number Z"),
               ("axial_strain", ("fabric_A",), EA, "fabric anisotropy A (Eq. 13)"),
               ("axial_strain", ("excess_pore_pressure_kPa",), EA, "excess pore pressure Δu (kPa)"))
LEGEND = {"coordination": "Z", "mechanical_coordination": "mechanical Z"}  # curves that share a panel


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


def unit(key) -> tuple[float, str] | None:
    """(factor, unit) that turn a value stored under ``key`` (SI, or as its name says: ``q_kPa``) into the
    field's units; None for a dimensionless value or a count."""
    key = str(key)
    if key in UNITS:
        return UNITS[key]
    for suffix, factor, name in SUFFIXES:
        if key.endswith(suffix):
            return factor, name
    return (100.0, "%") if any(word in key for word in PERCENT) else None


def _val(v, key=None) -> str:
    """A value stored under ``key`` as short text in the field's units, the unit included."""
    u = None if key is None else unit(key)
    if u is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return _fmt(v)
    return _fmt(float(v) * u[0]) + ("" if u[1] == "°" else NBSP) + u[1]


def _num(text: str, key=None, with_unit: bool = False) -> str:
    """A CSV cell of column ``key``: numbers in the field's units (the unit in the header, :func:`_head`,
    or ``with_unit``), formatted as :func:`_fmt` does; other text as it is."""
    try:
        v = float(text) if text not in ("", None) else None
    except ValueError:
        return text
    if with_unit and v is not None:
        return _val(v, key)
    u = None if key is None else unit(key)
    return "—" if v is None else _fmt(v * u[0] if u and math.isfinite(v) else v)


def _head(key) -> str:
    """A column's header: its key and, where it has one, its unit."""
    u = unit(key)
    return f"{key} ({u[1]})" if u else str(key)


def _csv_table(header, rows, attrs="", cells=None) -> str:
    """A table of CSV rows (dicts of strings) with units in the header; ``cells(column, row)`` may
    override a cell (None: the number in the field's units)."""
    def cell(c, r):
        shown = cells(c, r) if cells else None
        return _num(r[c], c) if shown is None else shown
    return _table([_head(c) for c in header], [[cell(c, r) for c in header] for r in rows], attrs)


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


def _section(title, content, ident=None) -> str:
    if not content:
        return ""
    if ident is None:
        return f"<h2>{_e(title)}</h2>\n{content}\n"
    return f"<section id=\"{_e(ident)}\"><h2>{_e(title)}</h2>\n{content}\n</section>\n"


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
    """history.csv as (header, rows of strings, {column: array} or None, a note on it); empty when the
    file is missing."""
    path = folder / "history.csv"
    rows = read_csv_rows(path, f"report {str(folder)!r}: history") if path.is_file() else []
    try:
        col, note = read_history(folder), ""
    except ValueError as e:
        col, note = None, str(e)
    return (list(rows[0]) if rows else []), rows, col, note


def _leaves(d: dict, depth: int, longest: int, path=()) -> list:
    """(label, value in its units) of the values in nested dicts ``d``, ``depth`` levels down at most;
    lists of at most ``longest`` plain values joined. A value's unit is that of the nearest key on its
    path that has one."""
    out = []
    for k, v in d.items():
        here = (*path, str(k))
        key = next((h for h in reversed(here) if unit(h)), None)
        if isinstance(v, dict):
            out += _leaves(v, depth, longest, here) if len(here) < depth else []
        elif isinstance(v, list):
            if len(v) <= longest and all(not isinstance(x, (dict, list)) for x in v):
                out.append((": ".join(here), ", ".join(_val(x, key) for x in v)))
        else:
            out.append((": ".join(here), _val(v, key)))
    return out


def _figure_png(draw) -> bytes:
    """PNG bytes of a matplotlib figure drawn by ``draw(plt)`` (Agg backend)."""
    from grainlab.experiments.report import png_bytes, pyplot  # matplotlib only when a figure is drawn

    return png_bytes(draw(pyplot()), dpi=100)


def _factor(key) -> float:
    u = unit(key)
    return u[0] if u else 1.0


def _panels(plt, col: dict, lab, panels):
    """One row of panels of a run's curves in the field's units, the lab's (crosses) overlaid."""
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6), squeeze=False)
    for ax, (x, ys, xl, yl) in zip(axes[0], panels):
        for y in ys:
            ax.plot(_factor(x) * col[x], _factor(y) * col[y], "-", label=LEGEND.get(y, "grainlab"))
            if lab is not None and x in lab and y in lab:
                ax.plot(_factor(x) * lab[x], _factor(y) * lab[y], "kx", ms=4, label="lab")
        if "log" in xl:  # plain numbers on the ticks (100, 200), not 2×10²
            from matplotlib.ticker import LogFormatter

            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(LogFormatter())
            ax.xaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False))
        ax.set(xlabel=xl, ylabel=yl)
        ax.grid(alpha=0.3)
        if len(ys) > 1 or lab is not None:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# -- a run --------------------------------------------------------------------------------------------
def _run(folder: Path):
    run = _json(folder, "run.json")
    has_summary = (folder / "summary.json").is_file()
    s = _json(folder, "summary.json") if has_summary else {}
    status = s.get("status", "running or stopped (no summary.json)")
    header, rows, col, history_note = _history(folder)
    cfg = s.get("inputs") or run.get("config") or {}
    parts = [f"<h1>Run {_e(folder.name)}: {_e(status)}</h1>"]
    if (folder.parent.parent / "sweep.json").is_file():
        parts.append(f"<p>Part of sweep <a href=\"../../report.html\">{_e(folder.parent.parent.name)}</a></p>")
    if not has_summary:
        parts.append(_note(f"No summary.json: the run is still running, or was killed before it finished "
                           f"(continue with: grainlab resume {folder}). Shown: what the folder holds so far "
                           f"({len(rows)} history rows)."))
    elif s.get("reason"):
        parts.append(_note(f"{status}: {s['reason']}"))
    if history_note:
        parts.append(_note(history_note))
    parts.append(_section("Results", _headline(s, col, cfg), "headline"))
    lab, lab_note = _lab_curves(run.get("lab"))
    curves = (_img(_figure_png(lambda plt: _panels(plt, col, lab, CURVES)), "q against εa, εv against εa and q "
                   "against p′") if col is not None else "<p>No curves yet (no history rows).</p>")
    parts.append(_section("Curves", curves + lab_note, "curves"))
    parts.append(_section("Lab comparison", _lab(s.get("lab"), run.get("lab"))))
    parts.append(_details(folder, s, col))
    parts.append(_section("Run times", _kv(_times(s, len(rows)))))
    env = dict(s.get("environment") or run.get("environment") or {})
    if "threading_layer" in s:
        env["threading layer"] = s["threading_layer"]
    parts.append(_section("Environment", _kv(env.items())))
    table = _csv_table(header, rows)
    parts.append(_section("History", f"<details><summary>history.csv: {len(rows)} rows</summary>{table}</details>"
                          if rows else "<p>No history.csv yet.</p>"))
    parts.append(_section("Inputs", _kv((k, _val(v, k)) for k, v in cfg.items()), "inputs"))
    return f"{folder.name}: {status}", "".join(parts)


def _headline(s: dict, col, cfg: dict) -> str:
    """e0, peak q and peak φ′ with the axial strain at which each occurs, and εv at the end (Δu too where
    undrained), as cards; from summary.json, else from the history so far."""
    init, peak, final = s.get("initial", {}), s.get("peak", {}), s.get("final", {})
    so_far = not peak and col is not None and all(c in col for c in COLUMNS)
    if so_far:
        h = History(history_rows(col))
        init, peak = {"void_ratio": h.rows[0][COLUMNS.index("void_ratio")]}, h.peaks()
        final = dict(zip(COLUMNS, h.rows[-1]))
    if not peak:
        return "<p>No results yet.</p>"

    def at(strain):
        return "" if strain is None else f"at εa = {_val(strain, 'axial_strain')}"
    cards = [("e0 (after consolidation)", _val(init.get("void_ratio")), ""),
             ("peak q", _val(peak.get("q_kPa"), "q_kPa"), at(peak.get("axial_strain"))),
             ("peak φ′", _val(peak.get("friction_angle_deg"), "friction_angle_deg"),
              at(peak.get("friction_angle_axial_strain"))),
             ("εv at the end (contraction > 0)", _val(final.get("volumetric_strain"), "volumetric_strain"),
              at(final.get("axial_strain")))]
    du = final.get("excess_pore_pressure_kPa")
    if isinstance(du, (int, float)) and math.isfinite(du):
        cards.append(("Δu at the end", _val(du, "excess_pore_pressure_kPa"), at(final.get("axial_strain"))))
    html_cards = "".join(f"<div class=\"card\"><div class=\"what\">{_e(w)}</div><div class=\"value\">{_e(v)}</div>"
                         f"<div class=\"at\">{_e(a)}</div></div>" for w, v, a in cards)
    test = [cfg.get("path"), cfg.get("p0") is not None and f"p0 = {_val(cfg['p0'], 'p0')}",
            cfg.get("n") is not None and f"{cfg['n']} grains ({cfg.get('shapes', 'spheres')})",
            cfg.get("preset") and f"preset {cfg['preset']}"]
    return ((_note("So far, from history.csv (the run has no summary.json).") if so_far else "")
            + f"<div class=\"cards\">{html_cards}</div><p class=\"test\">{_e(', '.join(t for t in test if t))}</p>")


def _lab_curves(lab_file):
    """The lab curves of a run (its run.json's ``lab``) for the plots, and a note when they cannot be read."""
    if not lab_file or not Path(lab_file).is_file():
        return None, ""
    try:
        return read_lab(lab_file), ""
    except ValueError as e:
        return None, _note(f"The lab curves are not overlaid: {e}")


def _details(folder: Path, s: dict, col) -> str:
    """The sections between a run's lab comparison and its run times: initial state, peak, end, fabric,
    the other curves and the other images of the folder."""
    init = s.get("initial", {})
    prep = s.get("preparation") or ({"sample": s["sample"].get("file")} if isinstance(s.get("sample"), dict) else {})
    parts = [_section("Initial state (after consolidation)",
                      _kv((label, _val(init[k], k)) for label, k in INITIAL if k in init)
                      + _kv(("preparation: " + k, _val(v, k)) for k, v in prep.items()))]
    peak = dict(s.get("peak", {}))
    if "max_dilatancy" in s:
        peak["max dilatancy"] = s["max_dilatancy"]
    parts.append(_section("Peak", _kv((k, _val(v, k)) for k, v in peak.items())))
    parts.append(_section("Final", _kv((k, _val(v, k)) for k, v in s.get("final", {}).items())))
    fabric = [(f"{k} {when}", d[k]) for when, d in (("initial", init), ("final", s.get("final", {})))
              for k in ("coordination", "mechanical_coordination", "fabric_A") if k in d]
    parts.append(_section("Fabric", _kv(fabric)))
    more = [c for c in MORE_CURVES if col is not None and all(np.isfinite(col.get(y, [np.nan])).any() for y in c[1])]
    if more:
        parts.append(_section("More curves", _img(_figure_png(lambda plt: _panels(plt, col, None, more)),
                                                  "void ratio, coordination and fabric (and Δu)")))
    pngs = sorted(p for p in folder.glob("*.png") if p.name not in RUN_PLOTS)  # those: drawn above, in %
    imgs = "".join(_img(p.read_bytes(), p.name) for p in pngs)
    parts.append(_section("Sample and other images", f"<div class=\"plots\">{imgs}</div>" if imgs else ""))
    return "".join(parts)


def _times(s: dict, rows: int) -> list:
    steps, wall, prep = s.get("steps"), s.get("wall_clock_s"), s.get("preparation") or {}
    all_steps = (steps or 0) + prep.get("steps", 0)
    per_step = f"{_fmt(1e6 * wall / all_steps)}{NBSP}µs" if wall and all_steps else None
    return [("wall clock", _val(wall, "wall_clock_s")), ("loading steps", steps),
            ("per step (wall clock ÷ loading + preparation steps)", per_step),
            ("preparation compactions", prep.get("compactions")), ("preparation steps", prep.get("steps")),
            ("history rows", s.get("rows", rows)), ("checkpoints", s.get("checkpoints")),
            ("resumes", len(s.get("resumes") or []))]


def _lab(lab, lab_file) -> str:
    """The table of the model against the lab curves (summary['lab']), each value in its curve's unit, with
    a note on the curves."""
    if not isinstance(lab, dict):
        return ""
    rows = []
    for curve, c in lab.items():
        if not isinstance(c, dict):
            continue
        end, peak = c.get("end", {}), c.get("peak", {})
        rows.append((curve, _val(c.get("rms"), curve), _val(end.get("axial_strain"), "axial_strain"),
                     *(_val(end.get(k), curve) for k in ("model", "lab", "error")), _val(peak.get("model"), curve),
                     _val(peak.get("model_axial_strain"), "axial_strain"), _val(peak.get("lab"), curve),
                     _val(peak.get("lab_axial_strain"), "axial_strain"), _val(peak.get("error"), curve),
                     _val(peak.get("relative_error"), "relative_error")))
    header = ("curve", "RMS difference", "end εa", "end model", "end lab", "end error", "peak model",
              "at εa", "peak lab", "at εa", "peak error", "relative error")
    shown = lab_file or lab.get("file")
    note = (f"The curves above overlay the lab curves of {shown}." if lab_file and Path(lab_file).is_file()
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
                  ("wall clock", _val(sweep.get("wall_clock_s"), "wall_clock_s")),
                  ("scheduler", sweep.get("scheduler")),
                  ("workers", sweep.get("workers")), ("varied", ", ".join(sweep.get("varied", []))),
                  ("started", sweep.get("started")), ("finished", finished)])]
    if not table.is_file():
        parts.append(_note("No table.csv yet."))

    # each run's own page, linked from the table
    linked, notes = [], []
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
        linked.append({**r, "run": link})

    def cell(c, r):  # the error's first line here, the whole of it under "Failed runs"
        return r["run"] if c == "run" else r[c].splitlines()[0] if c == "error" and r[c] else None
    parts.append(_section("Runs", _csv_table(columns, linked, " id=\"runs\"", cell) + "".join(map(_note, notes))))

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
                label = (", ".join(f"{v} = {_num(r[v], v, with_unit=True)}" for v in varied) or r.get("label")
                         or r.get("run", r["folder"]))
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
        ea = 100.0 * col["axial_strain"]
        a.plot(ea, col.get("q_kPa", np.nan * ea), label=label)
        b.plot(ea, 100.0 * col.get("volumetric_strain", np.nan * ea), label=label)
    a.set(xlabel=EA, ylabel="deviatoric stress q (kPa)")
    b.set(xlabel=EA, ylabel="volumetric strain εv (%, contraction > 0)")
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
            + (f"<details><summary>measured</summary>{_kv(_leaves(measured, 99, 99))}</details>" if measured else "")
            + (_table(["run", "status", "error"], runs) if runs else "")
            + (f"<details><summary>data.csv: {len(rows)} rows</summary>{_csv_table(list(rows[0]), rows)}</details>"
               if rows else ""))


def _extras(folder: Path) -> str:
    parts = []
    figures = [folder] if (folder / "figure.json").is_file() else []
    figures += sorted(p.parent for p in folder.glob("*/figure.json"))  # the figures of a grainlab paper folder
    parts += [_figure(f) for f in figures]
    if (folder / "calibration.json").is_file():
        # top-level values, tables one level down (best set, test, optimiser), short lists
        scalars = _leaves(_json(folder, "calibration.json"), 2, 12)
        pngs = sorted(p for p in folder.glob("*.png") if p.name != "figure.png")
        parts.append(_section("Calibration", _kv(scalars) + "".join(_img(p.read_bytes(), p.name) for p in pngs)))
    return "".join(parts)
