"""The validation figures and table of docs/fidelity.md, section 6, from `grainlab validate` folders.

    python benchmarks/toyoura/figures.py --run toyoura-spheres=VAL_DIR [--run paper-spheres=VAL_DIR2]
        [--calibration toyoura-spheres=RUN_DIR] [--out docs/figures] [--json benchmarks/results/toyoura-spheres]

For each preset: the drained tests in the layout of the paper's Fig. 18 (q and εv against εa) and the
undrained ones in that of Fig. 20 (q against εa, q against p′), each run beside its DM04 curve (dashed,
same colour); and one row per test (peak q, peak φ′, εv at 20 %, smallest p′, q at 15 %, with the errors
against DM04 and the grade) in ``validation-<preset>.json`` and as a Markdown table on standard output.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


import numpy as np

from grainlab.experiments import report
from grainlab.io import results
from grainlab.studies import paper_figures, reference


def _result(folder: Path) -> paper_figures.Result:
    cfg = json.loads((folder / "run.json").read_text())["config"]
    return paper_figures.Result(folder.name, cfg, {}, report.read_history(folder))


def _row(r: paper_figures.Result) -> dict:
    fit = paper_figures.against_dm04(r)
    n = r.config["porosity"]
    row = {"test": r.config["path"], "e0": round(n / (1 - n), 3), "p0_kPa": r.config["p0"] / 1e3,
           "e0_reached": float(r.history["void_ratio"][0])}
    for key in ("peak_q_kPa", "peak_friction_angle_deg", "volumetric_strain_20", "p_min_kPa", "q_15_kPa"):
        if key in fit:
            row[key] = fit[key]
    row["grade"] = fit["grade"]
    row["graded_on"] = fit["graded_on"]
    return row


def _not_run(folder: Path) -> dict:
    """The row of a run that ended before its loading (a refused preparation): its reason."""
    summary = json.loads((folder / "summary.json").read_text())
    cfg, n = summary["inputs"], summary["inputs"]["porosity"]
    reason = summary.get("reason", summary.get("status", "?"))
    for prefix in ("before the loading: ", "bad input: "):
        reason = reason.removeprefix(prefix)
    return {"test": cfg["path"], "e0": round(n / (1 - n), 3), "p0_kPa": cfg["p0"] / 1e3, "grade": "not run",
            "failed": reason.replace("|", "/")}


def _draw(preset: str, res: list, out: Path) -> list[str]:
    plt = report.pyplot()
    written = []
    for kind, panels in (("drained", (("axial_strain", "q_kPa"), ("axial_strain", "volumetric_strain"))),
                         ("undrained", (("axial_strain", "q_kPa"), ("p_kPa", "q_kPa")))):
        runs = [r for r in res if r.config["path"].startswith(kind)]
        if not runs:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
        states = sorted({(r.config["porosity"], r.config["p0"]) for r in runs})
        colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(states)))  # one colour per (e0, p0)
        for r in sorted(runs, key=lambda r: (r.config["porosity"], r.config["p0"], r.config["path"])):
            n = r.config["porosity"]
            label = f"e0 {n / (1 - n):.3f}, {r.config['p0'] / 1e3:g} kPa"
            colour = colours[states.index((n, r.config["p0"]))]
            ref = paper_figures.dm04(r)
            lab = reference.curves(ref)
            first = r.config["path"].endswith("compression")  # compression and extension share a colour
            for ax, (x, y) in zip(axes, panels):
                sx = 100.0 if x == "axial_strain" else 1.0
                sy = 100.0 if y == "volumetric_strain" else 1.0
                ax.plot(sx * r.history[x], sy * r.history[y], lw=1.2, color=colour, label=label if first else None)
                ax.plot(sx * lab[x], sy * lab[y], "--", lw=0.9, color=colour)
        names = {"axial_strain": "axial strain εa (%)", "q_kPa": "deviatoric stress q (kPa)",
                 "volumetric_strain": "volumetric strain εv (%, contraction > 0)",
                 "p_kPa": "mean effective stress p′ (kPa)"}
        for ax, (x, y) in zip(axes, panels):
            ax.set(xlabel=names[x], ylabel=names[y])
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=6)
        layout = "Fig. 18" if kind == "drained" else "Fig. 20"
        fig.suptitle(f"{preset}, N = {runs[0].config['n']}: {kind} tests (lines) against DM04 (dashed; a model, not "
                     f"lab data), the layout of the paper's {layout}", fontsize=9)
        fig.tight_layout()
        path = out / f"toyoura-validation-{preset}-{kind}.png"
        report.save_png(fig, path)
        written.append(str(path))
    return written


def _fmt(v, pct=False, digits=0):
    if v is None:
        return "—"
    return f"{100 * v:.{max(digits, 1)}f}" if pct else f"{v:.{digits}f}"


def table(rows: list[dict]) -> str:
    head = ("| test | e0 asked (reached) | peak q (kPa): model / DM04 (error) | peak φ′ (°): model / DM04 "
            "| εv at 20 % (%): model / DM04 | smallest p′ (kPa): model / DM04 "
            "| q at 15 % (kPa): model / DM04 (error) | verdict |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if "failed" in r:  # refused or failed before the loading: the reason, in the verdict's column
            lines.append(f"| {r['test']}, {r['p0_kPa']:g} kPa | {r['e0']:.3f} (—) | — | — | — | — | — | "
                         f"not run: {r['failed']} |")
            continue
        q, phi = r["peak_q_kPa"], r["peak_friction_angle_deg"]
        cells = [f"{r['test']}, {r['p0_kPa']:g} kPa" + (" (the calibration test)" if r.get("calibration") else ""),
                 f"{r['e0']:.3f} ({r['e0_reached']:.3f})",
                 f"{q['model']:.0f} / {q['reference']:.0f} ({100 * q['relative_error']:+.0f} %)",
                 f"{phi['model']:.1f} / {phi['reference']:.1f}"]
        ev = r.get("volumetric_strain_20")
        cells.append("—" if ev is None else f"{_fmt(ev['model'], True)} / {_fmt(ev['reference'], True)}")
        pm, q15 = r.get("p_min_kPa"), r.get("q_15_kPa")
        cells.append("—" if pm is None else f"{pm['model']:.0f} / {pm['reference']:.0f}")
        cells.append("—" if q15 is None or q15["model"] is None else
                     f"{q15['model']:.0f} / {q15['reference']:.0f} ({100 * q15['relative_error']:+.0f} %)")
        cells.append(f"{r['grade']} ({'q at 15 %' if r['graded_on'] == 'q_15_kPa' else 'peak q'})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", action="append", required=True, metavar="PRESET=VALIDATION_DIR")
    ap.add_argument("--calibration", action="append", default=[], metavar="PRESET=RUN_DIR",
                    help="the calibration test's run folder, drawn with the drained tests")
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--json", default="benchmarks/results/toyoura-spheres")
    args = ap.parse_args(argv)
    extra = dict(a.split("=", 1) for a in args.calibration)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for item in args.run:
        preset, folder = item.split("=", 1)
        folders = sorted(p.parent for p in Path(folder, "runs").glob("*/summary.json"))
        if preset in extra:
            folders.insert(0, Path(extra[preset]))
        res = [r for r in map(_result, folders) if r.history is not None and paper_figures.dm04(r) is not None]
        rows = [_row(r) | ({"calibration": True} if preset in extra and r.label == Path(extra[preset]).name else {})
                for r in res] + [_not_run(f) for f in folders if f.name not in {r.label for r in res}]
        figs = _draw(preset, res, Path(args.out))
        results.write_json(Path(args.json) / f"validation-{preset}.json",
                           {"preset": preset, "source": reference.SOURCE, "folder": str(folder), "tests": rows,
                            "figures": figs, "grades": {str(g): sum(r["grade"] == g for r in rows)
                                                        for g in sorted({r["grade"] for r in rows}, key=str)}})
        print(f"\n### {preset}\n\n" + table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
