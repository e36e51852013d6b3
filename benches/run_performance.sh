#!/usr/bin/env bash
# The measurements behind the README's performance section and docs/performance.md, in one
# run on an otherwise idle machine. About 25 minutes on 2 cores.
#
#     bash benches/run_performance.sh [OUTDIR]      # default bench-results/ (untracked)
#
# Writes the CSVs and the PNG into OUTDIR; benches/results/ and docs/img/ keep the
# measurements the docs quote (copy the new files there to update them).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-bench-results}"
mkdir -p "$OUT"
python benches/lyapunov_vs_peers.py --sizes 500 1000 2000 4000 --repeat 3 \
    --csv "$OUT/lyapunov_vs_peers.csv" --plot "$OUT/lyapunov_vs_peers.png"
python benches/lqr_vs_scipy.py --sizes 200 400 800 --newton --csv "$OUT/lqr_vs_scipy.csv"
python benches/redesign_vs_reference.py --model lumped --sizes 9x50 \
    --csv "$OUT/redesign_vs_reference_2000.csv"
python benches/redesign_vs_reference.py --model truss --sizes 100 \
    --csv "$OUT/redesign_vs_reference_truss.csv"
python benches/redesign_vs_reference.py --model frame --sizes 67 \
    --csv "$OUT/redesign_vs_reference_frame.csv"
