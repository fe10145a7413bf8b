#!/usr/bin/env bash
# Times `wingfit reconstruct` and `wingfit fill` against Python peers written as a capable user
# would (pandas read_csv and to_csv; numpy batched normal equations for the DLT; csaps for the
# gaps), on a 4-camera DLTdv set of 250 points x 4000 frames (a million point-frames, ~8% of 2D
# samples missing) made in a temporary folder, best of 3 each (each run after a sync), and checks
# that the outputs agree. It prints the load average first and each side's CPU time: on a shared
# machine the wall-time ratio moves with the other work, since that takes cores from wingfit's
# threads more than from the single-threaded peers.
#   bash bench/peer.sh [--points N --frames N --max-gap N --smooth P|auto --repeat N --tolerance T]
# The Python side runs in bench/.venv (numpy<2, csaps and pandas), made here on first use.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=${CARGO_TARGET_DIR:-$PWD/target}/release/wingfit
venv=bench/.venv
if [[ ! -x $venv/bin/python ]] || ! "$venv/bin/python" -c 'import pandas, csaps, numpy' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "numpy<2" "csaps==1.3.*" "pandas<3"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$venv/bin/python" bench/peer.py bench --wingfit "$bin" --dir "$work" --cores "$(nproc)" "$@"
