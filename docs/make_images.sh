#!/usr/bin/env bash
# Remakes the README's pictures from the bundled sample: the Blender add-on's composite and
# `wingfit overlay` for the same frame of camera 1, both cropped to the bird and enlarged 3x.
# Needs what tests/run_all.sh installs (.venv, .venv-blender).
#   bash docs/make_images.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
frame=42
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bin=target/release/wingfit
"$bin" run examples/sample/session.toml --out "$work/fit" --progress none >/dev/null
"$bin" overlay examples/sample/session.toml --fit "$work/fit" --camera side --out "$work/ov" \
  --frames "$frame..$frame" --progress none >/dev/null
BLENDER_USER_RESOURCES="$work/blender_user" .venv-blender/bin/python docs/render_composite.py "$work" "$frame" >/dev/null
.venv/bin/python - "$work" "$frame" <<'PY'
import sys
from PIL import Image
work, frame = sys.argv[1], int(sys.argv[2])
box = (540, 440, 720, 600)
for src, dst in [(f"{work}/composite/side_{frame:05d}.png", "docs/blender_composite.png"), (f"{work}/ov/side_{frame:05d}.png", "docs/wingfit_overlay.png")]:
    im = Image.open(src).convert("RGB").crop(box)
    im.resize((im.width * 3, im.height * 3), Image.LANCZOS).save(dst, optimize=True)
    print("wrote", dst)
PY
