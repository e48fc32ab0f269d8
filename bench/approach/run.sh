#!/usr/bin/env bash
# Approach benchmarks, Rust and references in one run: builds socrates (release), runs
# `socrates approach bench`, then the NumPy/SciPy and OMPL references on the same problems,
# and prints the side-by-side table (also written to OUT/report.md).
# Usage: bash bench/approach/run.sh [OUT]   (default out/bench-approach)
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-out/bench-approach}"
venv="${SOCRATES_BENCH_VENV:-$HOME/.cache/socrates/bench-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q -r bench/approach/requirements.txt
cargo build --release -q -p socrates
./target/release/socrates approach bench --out "$out"
"$venv/bin/python" bench/approach/reference.py "$out"
