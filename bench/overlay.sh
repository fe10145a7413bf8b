#!/usr/bin/env bash
# Times `wingfit overlay` drawing 500 frames at 1280x1024 over footage (PNG in, PNG out), the
# target being under 10 s. A 500-frame synthetic capture with footage is made first (not timed).
#   bash bench/overlay.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/wingfit
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" synth --rig rigs/red_winged_blackbird.toml --out "$work/cap" --frames 500 >/dev/null
"$bin" run "$work/cap/session.toml" --out "$work/fit" --progress none >/dev/null
for format in png exr; do
  start=$(date +%s%N)
  "$bin" overlay "$work/cap/session.toml" --fit "$work/fit" --camera side --out "$work/ov_$format" \
    --format "$format" --progress none >/dev/null
  end=$(date +%s%N)
  n=$(ls "$work/ov_$format" | wc -l)
  ms=$(( (end - start) / 1000000 ))
  printf 'overlay, %s: %d frames of 1280x1024 over footage in %d.%02d s (%d cores)\n' \
    "$format" "$n" $((ms / 1000)) $((ms % 1000 / 10)) "$(nproc)"
done
