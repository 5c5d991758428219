"""Side-by-side table of grainlab and YADE benchmark results (JSON lines from `grainlab bench` and
benchmarks/peers/yade_bench.py).

    python benchmarks/compare.py benchmarks/results
"""

import json
import sys
from pathlib import Path


def load(path: Path) -> dict:
    rows = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                rows[r["n"]] = r
    return rows


def main(folder: str) -> None:
    d = Path(folder)
    print("| N | threads | grainlab ms/step | YADE ms/step | speed-up | grainlab contacts | YADE contacts |")
    print("|---|---|---|---|---|---|---|")
    for threads in (2, 1):
        g = load(d / f"grainlab-threads{threads}.jsonl")
        y = load(d / f"yade-threads{threads}.jsonl")
        for n in sorted(g):
            gm = g[n]["seconds_per_step"] * 1e3
            if n in y:
                ym = y[n]["seconds_per_step"] * 1e3
                print(f"| {n} | {threads} | {gm:.3f} | {ym:.3f} | {ym / gm:.1f}x | {g[n]['contacts_mean']:.0f} | "
                      f"{y[n]['contacts_mean']:.0f} |")
            else:
                print(f"| {n} | {threads} | {gm:.3f} | – | – | {g[n]['contacts_mean']:.0f} | – |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "benchmarks/results")
