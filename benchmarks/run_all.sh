#!/usr/bin/env bash
# Reproduce the figures of docs/performance.md: grainlab (2 and 1 threads) and YADE on the same packings.
# Needs the Debian package yade for the peer runs (apt-get install -y yade); skipped when absent.
set -euo pipefail
cd "$(dirname "$0")/.."
out=benchmarks/results
cases=${CASES:-$(mktemp -d)}
mkdir -p "$out"
grainlab bench --steps 1000 --export "$cases" > "$out/grainlab-threads2.jsonl"
grainlab bench --steps 1000 --threads 1 > "$out/grainlab-threads1.jsonl"
grainlab bench --n 1000000 --steps 50 > "$out/grainlab-n1000000-threads2.jsonl"  # mirror-tiled packing
python benchmarks/profile_step.py --n 7500 --out "$out/profile-n7500.json" > /dev/null
python benchmarks/profile_step.py --n 1000 --shape polyhedron --out "$out/profile-poly-n1000.json" > /dev/null
if command -v liggghts >/dev/null; then  # grainlab 1 and 2 threads against LIGGGHTS 1 and 2 MPI ranks
  python benchmarks/peers/compare_triaxial.py --out "$cases/peers" --n 7500 --porosity 0.42 --axial-strain 0.005 \
    --threads 2 --grainlab-threads 1,2 --liggghts-ranks 1,2 --skip-yade
  cp "$cases/peers/comparison.json" "$out/peers-triaxial-n7500.json"
fi
if command -v yade >/dev/null; then
  for j in 2 1; do
    : > "$out/yade-threads$j.jsonl"
    for n in 1000 7500 30000 100000; do
      sed -i 's/"steps": [0-9]*/"steps": 300/' "$cases/n$n/case.json"
      yade -j$j -n -x benchmarks/peers/yade_bench.py "$cases/n$n" "$cases/n$n/yade-j$j.json" > "$cases/n$n/yade-j$j.log" 2>&1
      cat "$cases/n$n/yade-j$j.json" >> "$out/yade-threads$j.jsonl"
    done
  done
else
  echo "yade not installed: peer runs skipped" >&2
fi
python benchmarks/compare.py "$out"
python benchmarks/checkpoint_bench.py > "$out/checkpoint.jsonl"
python benchmarks/sweep_bench.py --out "$out/sweep.json"
