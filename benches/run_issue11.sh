#!/usr/bin/env bash
# The measurements behind the README's performance section and docs/performance.md
# (issue 11), in one run on an otherwise idle machine. About 25 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
python benches/lyapunov_vs_peers.py --sizes 500 1000 2000 4000 --repeat 3 \
    --csv benches/results/lyapunov_vs_peers.csv --plot docs/img/lyapunov_vs_peers.png
python benches/lqr_vs_scipy.py --sizes 200 400 800 --newton
python benches/redesign_vs_reference.py --model lumped --sizes 9x50 \
    --csv benches/results/redesign_vs_reference_2000.csv
python benches/redesign_vs_reference.py --model truss --sizes 100 \
    --csv benches/results/redesign_vs_reference_truss.csv
python benches/redesign_vs_reference.py --model frame --sizes 67 \
    --csv benches/results/redesign_vs_reference_frame.csv
