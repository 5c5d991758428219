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
