#!/usr/bin/env bash
# Times `wingfit run` on a long synthetic take (issue 14: 200,000 frames in under 8 s and under
# 1 GB of peak memory). The take is made first with `wingfit synth --generator independent
# --wind-tunnel --no-footage` (the wind-tunnel bird stays in both cameras' view however long the
# take; not timed), then `wingfit run` is timed with /usr/bin/time -v: wall-clock seconds, CPU
# seconds and the maximum resident set size (in MB of 10^6 bytes; time reports KiB). The load
# average is printed first: on a shared machine the wall time moves with the other work.
#   bash bench/long_take.sh [FRAMES ...]      (default: 20000 200000)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet -p wingfit
bin=${CARGO_TARGET_DIR:-$PWD/target}/release/wingfit
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
frames=("$@")
[[ ${#frames[@]} -gt 0 ]] || frames=(20000 200000)
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
for n in "${frames[@]}"; do
  "$bin" synth --rig rigs/red_winged_blackbird.toml --out "$work/take$n" --frames "$n" \
    --generator independent --wind-tunnel --no-footage --progress none >/dev/null 2>&1
  sync
  /usr/bin/time -v "$bin" run "$work/take$n/session.toml" --out "$work/fit$n" --progress none \
    >/dev/null 2>"$work/time$n.txt"
  awk -v n="$n" -F': ' '
    /Elapsed \(wall clock\)/ { k = split($2, t, ":"); wall = 0; for (i = 1; i <= k; i++) wall = wall * 60 + t[i] }
    /User time/ { user = $2 } /System time/ { sys = $2 }
    /Maximum resident set size/ { mb = $2 * 1024 / 1e6 }
    END { printf "wingfit run, %d frames: %.1f s wall, %.1f s CPU, %.0f MB peak\n", n, wall, user + sys, mb }
  ' "$work/time$n.txt"
  rm -rf "$work/take$n" "$work/fit$n"
done
