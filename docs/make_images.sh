#!/usr/bin/env bash
# Remakes the README's pictures from the bundled sample: the Blender add-on's composite and
# `wingfit overlay` for the same frame of camera 1, both cropped to the bird and enlarged 3x; the
# add-on's full bird rendered with EEVEE over the same frame of both cameras, side by side (2x);
# and the HTML report's angles and wingbeat sections as headless Chromium shows them.
# Needs what tests/run_all.sh installs (.venv, .venv-blender-5.0, tests/node, Debian's chromium).
#   bash docs/make_images.sh   (or WINGFIT_BIN=path/to/wingfit bash docs/make_images.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
# $WINGFIT_BIN: a binary built elsewhere, taken as the tests take it (and given to the add-on).
if [[ -z "${WINGFIT_BIN:-}" ]]; then
  cargo build --release --quiet
fi
frame=42
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bin=${WINGFIT_BIN:-target/release/wingfit}
"$bin" run examples/sample/session.toml --out "$work/fit" --progress none >/dev/null
# Its own fit for the report, with the bands (the add-on below runs the sample again in $work/fit).
"$bin" run examples/sample/session.toml --out "$work/report_fit" --bootstrap 200 --progress none >/dev/null
"$bin" overlay examples/sample/session.toml --fit "$work/fit" --camera side --out "$work/ov" \
  --frames "$frame..$frame" --progress none >/dev/null
BLENDER_USER_RESOURCES="$work/blender_user" .venv-blender-5.0/bin/python docs/render_composite.py "$work" "$frame" >/dev/null
.venv/bin/python - "$work" "$frame" <<'PY'
import sys
from PIL import Image
work, frame = sys.argv[1], int(sys.argv[2])
box = (540, 440, 720, 600)
for src, dst in [(f"{work}/composite/side_{frame:05d}.png", "docs/blender_composite.png"), (f"{work}/ov/side_{frame:05d}.png", "docs/wingfit_overlay.png")]:
    im = Image.open(src).convert("RGB").crop(box)
    im.resize((im.width * 3, im.height * 3), Image.LANCZOS).save(dst, optimize=True)
    print("wrote", dst)
# The full bird from the side camera (body and tail) and from the rear one (the mirrored wing).
panels = [Image.open(f"{work}/full_bird/{cam}_{frame:05d}.png").convert("RGB").crop(box) for cam, box in (("side", (480, 428, 700, 604)), ("rear", (512, 446, 732, 622)))]
panels = [p.resize((p.width * 2, p.height * 2), Image.LANCZOS) for p in panels]
gutter = 6
im = Image.new("RGB", (sum(p.width for p in panels) + gutter, panels[0].height), "white")
im.paste(panels[0], (0, 0))
im.paste(panels[1], (panels[0].width + gutter, 0))
im.save("docs/blender_full_bird.png", optimize=True)
print("wrote docs/blender_full_bird.png")
PY
# The report `wingfit run` wrote beside report.json, through the browser test's harness (which
# also screenshots every section); refused if the page logs an error or reaches outside itself.
if [[ ! -f "$work/report_fit/report.html" ]]; then
  echo "wingfit run wrote no $work/report_fit/report.html" >&2
  exit 1
fi
node tests/python/report_check.mjs "$work/report_fit/report.html" "$work/report_shots" >"$work/report_check.json"
.venv/bin/python - "$work/report_check.json" docs/report.png <<'PY'
import json
import sys
from PIL import Image
seen, dst = json.load(open(sys.argv[1])), sys.argv[2]
bad = [f"console: {c['text']}" for c in seen["console"] if c["type"] == "error" and not c.get("blocked_by_harness")]
bad += [f"page error: {e['message']}" for e in seen["page_errors"]]
bad += [f"request: {r['url']}" for r in seen["external_requests"]]
if bad:
    sys.exit("the report is not clean in the browser:\n  " + "\n  ".join(bad))
parts = []
for sid in ("angles", "wingbeat"):
    s = seen["sections"][sid]
    if not s.get("screenshot"):
        sys.exit(f"no screenshot of the report's {sid} section: {s.get('screenshot_error', 'section missing')}")
    parts.append(Image.open(s["screenshot"]).convert("RGB"))
im = Image.new("RGB", (max(p.width for p in parts), sum(p.height for p in parts)), "white")
y = 0
for p in parts:
    im.paste(p, (0, y))
    y += p.height
im.save(dst, optimize=True)
print("wrote", dst)
PY
