"""The loading-rate study (issue 20, target 4): one sample, drained compression at several inertial numbers.

    python benchmarks/rate_study.py --sample S.npz --preset PRESET --p0 P --rates 1e-3,3e-4,1e-4 \
        --axial-strain 0.20 --out DIR [--parallel 2] [--reference 1e-4]

Each rate is an ordinary ``grainlab triaxial --sample S.npz`` run (one thread, ``--parallel`` of them at a
time) into ``DIR/I-<rate>``; a finished run is reused. The table (``DIR/rate-study.json`` and a Markdown
table on stdout) gives, per rate: peak q, peak φ', εv at the target strain, the steps and the wall time
(the run's own ``wall_clock_s``, with ``--parallel`` runs sharing the cores), and the differences from the
``--reference`` rate: peak q in %, εv at the target in absolute strain. ``verdict`` says whether each rate
keeps peak q within 1 % and εv(target) within 0.1 % (1e-3 of strain) of the reference, the issue's test
for making a faster rate the default.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

Q_TOL = 0.01  # peak q within 1 % of the reference
EV_TOL = 1e-3  # εv at the target strain within 0.1 % (absolute strain) of the reference


def _run(sample, preset, p0, rate, strain, out, extra):
    folder = out / f"I-{rate:g}"
    summary = folder / "summary.json"
    if summary.exists():  # reused only if it is this run, complete
        s = json.loads(summary.read_text())
        inp = s.get("inputs", {})
        if (s.get("status") == "complete" and inp.get("preset") == preset and inp.get("p0") == p0
                and inp.get("inertial_number") == rate and inp.get("axial_strain") == strain
                and (s.get("sample") or {}).get("file") == str(sample) and not extra):
            return folder
    cmd = [sys.executable, "-m", "grainlab", "triaxial", "--preset", preset, "--sample", str(sample), "--p0", str(p0),
           "--inertial-number", str(rate), "--axial-strain", str(strain), "--threads", "1", "--out", str(folder),
           "--overwrite", *extra]
    with open(out / f"I-{rate:g}.log", "w") as log:
        subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT)
    return folder


def row_of(folder: Path) -> dict:
    s = json.loads((folder / "summary.json").read_text())
    return {"inertial_number": s["inputs"]["inertial_number"], "peak_q_kPa": s["peak"]["q_kPa"],
            "peak_q_axial_strain": s["peak"]["axial_strain"], "peak_phi_deg": s["peak"]["friction_angle_deg"],
            "final_axial_strain": s["final"]["axial_strain"], "ev_final": s["final"]["volumetric_strain"],
            "steps": s["steps"], "wall_clock_s": s["wall_clock_s"], "folder": str(folder)}


def compare(rows: list[dict], reference: float) -> list[dict]:
    ref = min(rows, key=lambda r: abs(r["inertial_number"] - reference))
    for r in rows:
        dq = (r["peak_q_kPa"] - ref["peak_q_kPa"]) / ref["peak_q_kPa"]
        dev = r["ev_final"] - ref["ev_final"]
        r.update(peak_q_diff=dq, ev_final_diff=dev, within=abs(dq) <= Q_TOL and abs(dev) <= EV_TOL)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| I | peak q (kPa) | Δ peak q | peak φ' (°) | εv at the end | Δ εv | steps | wall (s) | within 1 % / 0.1 % |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['inertial_number']:g} | {r['peak_q_kPa']:.1f} | {100 * r['peak_q_diff']:+.2f} % | "
                     f"{r['peak_phi_deg']:.2f} | {100 * r['ev_final']:.3f} % | {100 * r['ev_final_diff']:+.3f} % | "
                     f"{r['steps']} | {r['wall_clock_s']:.0f} | {'yes' if r['within'] else 'no'} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", required=True)
    ap.add_argument("--preset", required=True)
    ap.add_argument("--p0", type=float, required=True)
    ap.add_argument("--rates", default="1e-3,3e-4,1e-4")
    ap.add_argument("--axial-strain", type=float, default=0.20)
    ap.add_argument("--reference", type=float, default=1e-4)
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--out", required=True)
    ap.add_argument("extra", nargs="*", help="more grainlab triaxial options, after --")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rates = sorted(float(r) for r in a.rates.split(","))  # the slowest (most steps) first: the others fill in
    t0 = time.perf_counter()
    with ThreadPoolExecutor(a.parallel) as pool:
        folders = list(pool.map(lambda r: _run(a.sample, a.preset, a.p0, r, a.axial_strain, out, a.extra), rates))
    rows = compare(sorted((row_of(f) for f in folders), key=lambda r: -r["inertial_number"]),
                   a.reference)
    res = {"benchmark": "rate_study", "sample": a.sample, "preset": a.preset, "p0": a.p0,
           "axial_strain": a.axial_strain, "reference": a.reference, "q_tol": Q_TOL, "ev_tol": EV_TOL,
           "parallel": a.parallel, "wall_s": time.perf_counter() - t0, "rows": rows}
    tmp = out / ".rate-study.json.new"
    tmp.write_text(json.dumps(res, indent=1) + "\n")
    tmp.replace(out / "rate-study.json")
    print(table(rows))
    return res


if __name__ == "__main__":
    main()
