"""The HTML capture report (`wingfit run` writes DIR/report.html, `wingfit report FIT_DIR --out
FILE`) in headless Chromium: it loads with no console or page error and no request leaving the
file, has its nine sections with a picture each (or a note saying why not), every figure draws
something, and every value a figure says it shows is the one report.json holds there.
report_check.mjs drives the browser and only reports what it saw; this file judges."""

import html.parser
import json
import math
import os
import pathlib
import re
import subprocess

import pytest
from PIL import Image

from conftest import ROOT, data_dir, reseal

HERE = ROOT / "tests" / "python"
CHECK = HERE / "report_check.mjs"
PLAYWRIGHT = ROOT / "tests" / "node" / "node_modules" / "playwright-core"
CHROMIUM = pathlib.Path(os.environ.get("WINGFIT_CHROMIUM", "/usr/bin/chromium"))
RIG = ROOT / "rigs" / "red_winged_blackbird.toml"
SAMPLE = ROOT / "examples" / "sample" / "session.toml"
SECTIONS = ("capture", "calibration", "bones", "residuals", "angles", "wingbeat", "trajectories", "mesh", "overlay")
# Attributes that name something to fetch or go to; the contract allows only #fragments and
# data: URLs in them (an SVG's xmlns names a namespace and is not among them).
URL_ATTRIBUTES = {"src", "href", "xlink:href", "srcset", "poster", "action", "formaction", "background"}
# An SVG plot with fewer drawing elements than this (axes alone make a few) drew no data.
MIN_SVG_ELEMENTS = 5
MIN_SVG_SIZE = (200, 100)


def browse(report, out):
    """report_check.mjs's account of REPORT.html in Chromium, screenshots written under out."""
    if not PLAYWRIGHT.is_dir():
        pytest.fail(f"{PLAYWRIGHT} is missing: tests/run_all.sh installs it (npm, tests/node/package.json)")
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: tests/run_all.sh installs Debian's chromium")
    p = subprocess.run(["node", str(CHECK), str(report), str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"report_check.mjs failed:\n{p.stderr[-3000:]}"
    return json.loads(p.stdout)


def strict_json(text):
    """JSON as a browser's JSON.parse reads it: NaN and Infinity are not JSON."""

    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def resolve(doc, pointer):
    """RFC 6901: (True, value) for the value at pointer in doc, else (False, why)."""
    if pointer == "":
        return True, doc
    if not pointer.startswith("/"):
        return False, "a JSON Pointer starts with /"
    here = doc
    for raw in pointer[1:].split("/"):
        token = raw.replace("~1", "/").replace("~0", "~")
        if isinstance(here, dict):
            if token not in here:
                return False, f"no key {token!r}"
            here = here[token]
        elif isinstance(here, list):
            if not re.fullmatch(r"0|[1-9][0-9]*", token):
                return False, f"{token!r} is not an array index"
            i = int(token)
            if i >= len(here):
                return False, f"index {i} past the end ({len(here)})"
            here = here[i]
        else:
            return False, f"{token!r} under a {type(here).__name__}"
    return True, here


def is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def same_number(shown, held):
    if not (is_number(shown) and is_number(held)) or not (math.isfinite(shown) and math.isfinite(held)):
        return False
    d = abs(shown - held)
    return d <= 1e-12 or d <= 1e-9 * abs(held)


def value_problem(shown, held):
    """Why a figure's shown value is not report.json's (None when it is): numbers to relative
    1e-9 or absolute 1e-12, strings exactly, arrays of numbers elementwise at the same length."""
    if is_number(shown):
        return None if same_number(shown, held) else f"shows {shown!r}, report.json holds {held!r}"
    if isinstance(shown, str):
        return None if shown == held else f"shows {shown!r}, report.json holds {held!r}"
    if isinstance(shown, list) and all(is_number(v) for v in shown):
        if not isinstance(held, list) or len(held) != len(shown):
            n = len(held) if isinstance(held, list) else type(held).__name__
            return f"shows {len(shown)} numbers, report.json holds {n}"
        bad = [i for i, (a, b) in enumerate(zip(shown, held)) if not same_number(a, b)]
        return None if not bad else f"differs at {len(bad)} of {len(shown)} elements, first [{bad[0]}]: {shown[bad[0]]!r} vs {held[bad[0]]!r}"
    return f"shows {shown!r}: not a number, a string or an array of numbers"


def png_problem(path, box=None):
    """Why a screenshot is missing or blank (None when it is not); box, when given, is the
    element's size in CSS pixels, which the screenshot should be at a device scale of 1."""
    p = pathlib.Path(path) if path else None
    if p is None or not p.is_file() or p.stat().st_size == 0:
        return f"no screenshot at {path}"
    with Image.open(p) as im:
        im = im.convert("RGB")
        if im.getcolors(maxcolors=1) is not None:
            return f"{p.name} is a single colour {im.getpixel((0, 0))}"
        if box is not None and (abs(im.width - box["width"]) > 2 or abs(im.height - box["height"]) > 2):
            return f"{p.name} is {im.width}x{im.height}, the element {box['width']:.0f}x{box['height']:.0f}"
    return None


class _Scan(html.parser.HTMLParser):
    """What the contract forbids in the report's text: executable scripts, anything fetched from
    outside the file, JSON data blocks that do not parse."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.problems = []
        self.scripts = 0
        self._script = None

    def _url(self, tag, name, value):
        v = (value or "").strip()
        if not (v.startswith("#") or v.lower().startswith("data:")):
            self.problems.append(f"<{tag} {name}={v[:80]!r}>: neither a #fragment nor a data: URL")

    def _css(self, where, text):
        for m in re.finditer(r"url\(\s*(['\"]?)([^'\")]*)\1\s*\)", text, re.I):
            v = m.group(2).strip()
            if not (v.startswith("#") or v.lower().startswith("data:")):
                self.problems.append(f"{where}: url({v[:80]}) is fetched from outside the file")
        if re.search(r"@import", text, re.I):
            self.problems.append(f"{where}: @import")

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for name, value in attrs:
            if name in URL_ATTRIBUTES or (tag == "object" and name == "data"):
                self._url(tag, name, value)
            if name == "style" and value:
                self._css(f"<{tag} style>", value)
        if tag == "meta" and (a.get("http-equiv") or "").lower() == "refresh":
            self.problems.append("<meta http-equiv=refresh>")
        if tag == "script":
            self.scripts += 1
            kind = (a.get("type") or "").strip().lower()
            if kind != "application/json":
                self.problems.append(f"<script type={a.get('type')!r}>: only application/json data blocks are allowed")
            self._script = [kind]
        if tag == "style":
            self._script = ["style"]

    def handle_data(self, data):
        if self._script is not None:
            self._script.append(data)

    def handle_endtag(self, tag):
        if tag in ("script", "style") and self._script is not None:
            kind, text = self._script[0], "".join(self._script[1:])
            if kind == "style":
                self._css("<style>", text)
            elif kind == "application/json":
                try:
                    strict_json(text)
                except ValueError as e:
                    self.problems.append(f"a <script type=application/json> block is not JSON: {e}")
            self._script = None


def static_problems(text):
    scan = _Scan()
    scan.feed(text)
    scan.close()
    return scan.problems


def browser_problems(seen, report, show=(), absent=()):
    """Everything in report_check.mjs's account of a report that breaks the contract, given the
    fit's report.json; show and absent name sections this fit must draw, or must say it cannot."""
    problems = []
    for c in seen["console"]:
        # A load failure of a request the harness refused is reported as that request, below.
        if c["type"] == "error" and not c.get("blocked_by_harness"):
            problems.append(f"console error: {c['text'][:200]} ({c['location'].get('url')})")
    problems += [f"page error: {e['name']}: {e['message'][:200]}" for e in seen["page_errors"]]
    problems += [f"external request: {r['resource_type']} {r['url'][:120]}" for r in seen["external_requests"]]

    for sid in SECTIONS:
        s = seen["sections"][sid]
        if not s["present"]:
            problems.append(f"section {sid}: missing")
            continue
        if s["count"] != 1:
            problems.append(f"section {sid}: {s['count']} sections with this id")
        if not s["h2"]:
            problems.append(f"section {sid}: no <h2>")
        has_figures, notes = bool(s["figures"]), s["absent"]
        if has_figures and notes:
            problems.append(f"section {sid}: both figures and a wf-absent note")
        if not has_figures and not (notes and all(notes)):
            problems.append(f"section {sid}: neither a figure nor a wf-absent note saying why")
        if sid in show and not has_figures:
            problems.append(f"section {sid}: this fit has its data, but the section shows no figure ({notes})")
        if sid in absent and has_figures:
            problems.append(f"section {sid}: this fit has no data for it, but it shows {s['figures']}")
        why = png_problem(s.get("screenshot"), s["box"]) if s.get("screenshot") else f"no screenshot: {s.get('screenshot_error')}"
        if why:
            problems.append(f"section {sid}: {why}")

    ids = [f["id"] for f in seen["figures"]]
    problems += [f"figure id {i!r} is used {ids.count(i)} times" for i in sorted(set(ids)) if ids.count(i) > 1]
    for f in seen["figures"]:
        name = f"figure {f['id'] or '(no id)'}"
        if not (f["id"] or "").startswith("fig-"):
            problems.append(f"{name}: its id does not start with fig-")
        if f["section"] not in SECTIONS:
            problems.append(f"{name}: not inside one of the nine sections")
        if not f["caption"]:
            problems.append(f"{name}: no figcaption reading")
        if f["kind"] == "svg":
            box = f["media_box"]
            if f["svg_drawing_count"] < MIN_SVG_ELEMENTS:
                problems.append(f"{name}: the svg has {f['svg_drawing_count']} drawing elements {f['svg_elements']}")
            if box["width"] < MIN_SVG_SIZE[0] or box["height"] < MIN_SVG_SIZE[1]:
                problems.append(f"{name}: the svg is {box['width']:.0f}x{box['height']:.0f} px")
        elif f["kind"] == "img":
            if not (f["natural_width"] > 0 and f["natural_height"] > 0) or f["img_decode_error"]:
                problems.append(f"{name}: the image did not load ({f['natural_width']}x{f['natural_height']}, {f['img_decode_error']})")
            if not f["img_src_prefix"].startswith("data:image/"):
                problems.append(f"{name}: the image is not a data: image ({f['img_src_prefix']!r})")
        else:
            problems.append(f"{name}: holds neither an svg nor an img")
        problems += [f"{name}: {p}" for p in values_problems(f["data_values_raw"], report)]

    problems += [f"page.png: {why}" for why in [png_problem(seen["page_png"])] if why]
    pdf = seen["pdf"]
    if not pdf["path"] or pdf["bytes"] == 0 or not pathlib.Path(pdf["path"]).read_bytes().startswith(b"%PDF-"):
        problems.append(f"the page does not print: {pdf.get('error', pdf)}")
    return problems


def values_problems(raw, report):
    """A figure's data-values against report.json: each pointer resolves and holds what is shown."""
    if raw is None:
        return ["no data-values"]
    try:
        values = strict_json(raw)
    except ValueError as e:
        return [f"data-values is not JSON: {e}"]
    # A figure drawn only from the directory's CSVs shows nothing of report.json: {} is allowed.
    if not isinstance(values, dict):
        return [f"data-values is not a JSON object: {raw[:80]}"]
    out = []
    for pointer, shown in values.items():
        found, held = resolve(report, pointer)
        if not found:
            out.append(f"data-values {pointer!r} does not resolve in report.json: {held}")
        elif why := value_problem(shown, held):
            out.append(f"data-values {pointer!r} {why}")
    return out


def starling_session(tmp_path):
    """The starling wind-tunnel trial as tests/run.rs's starling_session writes it, with the
    body's forward axis."""
    d = data_dir("starling-windtunnel")
    path = tmp_path / "starling_session.toml"
    path.write_text(
        f'fps = 250.0\nunits = "m"\nup = "+z"\nrig = "{RIG}"\n[capture]\ndlt = "{d / "calib_02_dltCoefs.csv"}"\n'
        f'xypts = "{d / "r07_xypts.csv"}"\nmax_gap = 10\n[markers]\npt1 = "wrist"\npt2 = "elbow"\npt3 = "shoulder"\n'
        f'pt4 = "manus"\n[body]\nforward = "-y"\n'
    )
    return path


def fit(wingfit, tmp_path, bird):
    """`wingfit run` on one bird: (fit directory, its report.json, the sections it must draw,
    the sections it must say it cannot)."""
    if bird == "sample":
        session, footage = SAMPLE, True
    elif bird == "starling":
        session, footage = starling_session(tmp_path), False
    else:
        wingfit("synth", "--rig", RIG, "--generator", "independent", "--seed", 2, "--out", tmp_path / "cap", "--progress", "none")
        session, footage = tmp_path / "cap" / "session.toml", True
    out = tmp_path / "fit"
    # A short bootstrap, so that the angles carry their bands (200 draws is the documented run).
    wingfit("run", session, "--out", out, "--progress", "none", "--bootstrap", 20)
    report = json.loads((out / "report.json").read_text())
    # Every fit has its capture, bones, residuals, angles and trajectories; a wingbeat, a mesh
    # and an overlay only where report.json has cycles, a mesh area, and the session footage.
    show = {"capture", "bones", "residuals", "angles", "trajectories"}
    if (report.get("wingbeats") or {}).get("cycles"):
        show.add("wingbeat")
    if is_number(report.get("mesh_area_m2_mean")):
        show.add("mesh")
    if footage:
        show.add("overlay")
    if "calibration" in report:
        show.add("calibration")
    return out, report, show, set() if footage else {"overlay"}


BIRDS = ["sample", "starling", "independent"]


def report_html(out):
    html = out / "report.html"
    assert html.is_file(), f"wingfit run wrote no {html}"
    return html


@pytest.mark.parametrize("bird", BIRDS)
def test_report_in_the_browser_shows_what_report_json_holds(wingfit, tmp_path, bird):
    out, report, show, absent = fit(wingfit, tmp_path, bird)
    seen = browse(report_html(out), tmp_path / "shots")
    problems = browser_problems(seen, report, show, absent)
    warnings = [c["text"][:200] for c in seen["console"] if c["type"] == "warning"]
    checked = sum(len(strict_json(f["data_values_raw"] or "{}")) for f in seen["figures"] if not f["data_values_error"])
    print(f"{bird}: {len(seen['figures'])} figures, {checked} data-values, console warnings {warnings}")
    assert not problems, "\n".join(problems)
    # A page with no figures, or none tied to report.json, would pass the checks above vacuously.
    assert len(seen["figures"]) >= len(show), [f["id"] for f in seen["figures"]]
    assert checked >= 3, f"only {checked} data-values in the whole page"
    # The bootstrap's bands are drawn where report.json has them, and the figure says so.
    bands = report.get("uncertainty", {}).get("angles", {})
    angles = next(f for f in seen["figures"] if f["id"] == "fig-angles")
    shown = strict_json(angles["data_values_raw"] or "{}")
    for name, band in bands.items():
        assert f"/uncertainty/angles/{name}/median_width_deg" in shown, (name, sorted(shown))
    assert bands, f"{bird}: no bootstrap bands in report.json"


@pytest.mark.parametrize("bird", BIRDS)
def test_report_html_is_one_self_contained_file(wingfit, tmp_path, bird):
    out, *_ = fit(wingfit, tmp_path, bird)
    text = report_html(out).read_text(encoding="utf-8")
    problems = static_problems(text)
    assert not problems, "\n".join(problems)


def test_report_command_writes_a_report_of_the_fit_directory(wingfit, tmp_path):
    out, report, show, absent = fit(wingfit, tmp_path, "sample")
    dest = tmp_path / "elsewhere" / "report.html"
    dest.parent.mkdir()
    p = wingfit("report", out, "--out", dest, check=False)
    assert p.returncode == 0, p.stderr
    assert dest.is_file(), f"wingfit report wrote no {dest}"
    problems = static_problems(dest.read_text(encoding="utf-8"))
    assert not problems, "\n".join(problems)
    # The overlay needs the session's footage, which a fit directory alone may not reach: only
    # the sections every fit has are required here.
    seen = browse(dest, tmp_path / "shots")
    problems = browser_problems(seen, report, show - {"overlay"})
    assert not problems, "\n".join(problems)


def refused(wingfit, fit_dir, dest):
    """`wingfit report` on fit_dir must fail, write neither dest nor anything in the fit."""
    before = sorted(p.name for p in fit_dir.iterdir())
    p = wingfit("report", fit_dir, "--out", dest, check=False)
    assert p.returncode > 0, f"wingfit report succeeded:\n{p.stdout}"
    assert "panicked" not in p.stderr, p.stderr
    assert not dest.exists(), f"{dest} was written"
    assert list(dest.parent.iterdir()) == [], list(dest.parent.iterdir())
    assert sorted(q.name for q in fit_dir.iterdir()) == before
    return p.stderr


def test_report_without_joints_csv_names_it(wingfit, tmp_path):
    out, *_ = fit(wingfit, tmp_path, "sample")
    (out / "joints.csv").unlink()
    # Out of the manifest too, so what is refused is the missing file, not a changed fit.
    m = json.loads((out / "manifest.json").read_text())
    m["files"] = [f for f in m["files"] if f["name"] != "joints.csv"]
    (out / "manifest.json").write_text(json.dumps(m, indent=2) + "\n")
    (tmp_path / "dest").mkdir()
    err = refused(wingfit, out, tmp_path / "dest" / "report.html")
    assert "joints.csv" in err, err


def test_report_of_a_newer_report_version_is_refused(wingfit, tmp_path):
    out, *_ = fit(wingfit, tmp_path, "sample")
    path = out / "report.json"
    report = json.loads(path.read_text())
    assert report["report_version"] != 999
    report["report_version"] = 999
    path.write_text(json.dumps(report, indent=2) + "\n")
    reseal(out)
    (tmp_path / "dest").mkdir()
    err = refused(wingfit, out, tmp_path / "dest" / "report.html")
    assert "999" in err and re.search(r"report[_ ]version", err, re.I), err


BROKEN = """<!DOCTYPE html><html><head><meta charset="utf-8"><title>broken</title>
<script>console.error("x")</script><script>undefinedFunction()</script></head><body>
<section class="wf-section" id="bones"><h2>Bones</h2>
<figure class="wf-figure" id="fig-bones" data-values='{"/bones/0": 0.0251, "/bones/5": 1, "/name": "starling"}'>
<svg xmlns="http://www.w3.org/2000/svg" width="300" height="150"><rect width="300" height="150" fill="#fff"/></svg>
<figcaption>Bones.</figcaption></figure></section>
<section class="wf-section" id="mesh"><h2>Mesh</h2></section>
<section class="wf-section" id="calibration" style="color:#fff;background:#fff"><h2>Calibration</h2><p class="wf-absent">None.</p></section>
<section class="wf-section" id="overlay"><h2>Overlay</h2><img src="http://example.com/x.png">
<figure class="wf-figure" id="fig-overlay" data-values='{"/name": "wren"}'><img src="footage.png"><figcaption>Frame.</figcaption></figure></section>
</body></html>"""


# The policy the real report states, under which a script is refused rather than run.
CSP = """<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">"""


@pytest.mark.parametrize("policy", [False, True])
def test_the_checks_catch_a_broken_report(tmp_path, policy):
    """The harness on a page that breaks the contract on purpose, with and without a content
    security policy: each break is reported."""
    text = BROKEN.replace('<meta charset="utf-8">', '<meta charset="utf-8">' + CSP) if policy else BROKEN
    page = tmp_path / "broken.html"
    page.write_text(text)
    report = {"bones": [0.025], "name": "starling"}
    problems = "\n".join(browser_problems(browse(page, tmp_path / "shots"), report))
    # Run, the scripts log and throw; refused by the policy, each refusal is logged.
    if policy:
        ran = ["console error: Executing inline script violates"]
    else:
        ran = ["console error: x", "page error: ReferenceError: undefinedFunction is not defined"]
    for expect in ran + [
        "external request: image http://example.com/x.png",
        # A file beside the report is outside it too.
        f"external request: image {tmp_path.as_uri()}/footage.png",
        "section capture: missing",
        "section mesh: neither a figure nor a wf-absent note",
        "section calibration: calibration.png is a single colour",
        "data-values '/bones/0' shows 0.0251, report.json holds 0.025",
        "data-values '/bones/5' does not resolve",
        "figure fig-bones: the svg has 1 drawing elements",
        "figure fig-overlay: the image did not load",
        "data-values '/name' shows 'wren'",
    ]:
        assert expect in problems, f"{expect!r} not reported in:\n{problems}"
    assert "section bones" not in problems and "section overlay" not in problems, problems
    statics = "\n".join(static_problems(text))
    assert "<script type=None>" in statics and "http://example.com/x.png" in statics and "footage.png" in statics, statics
