"""A capture with both wings' markers (`[wings.left]` and `[wings.right]` in the session): each
wing is fitted on its own, and `wingfit export --bilateral fitted` puts both fits in one full bird.

The bird: two independent synthetic birds on one body (`wingfit synth --generator independent`,
the same cameras): the right wing of seed 1 beating at 15 Hz and the left wing of seed 2 at 11 Hz,
its own truth; so no wing is the other's mirror image. The left wing's shoulder, elbow and wrist
are hidden in both cameras over frames 50-89, longer than any gap is filled, so its fit lacks
them, and the full bird mirrors the right wing there and says so."""

import csv
import json

import numpy as np
import pytest

from conftest import BLENDER_LINES, ROOT, posed_frames, read_joints, run_blender_check
from conftest import run_wingfit as wingfit
from test_gltf import accessor, joint_heads, read_body, read_glb, rest_globals, validate, vane_ratios

RIG = ROOT / "rigs" / "red_winged_blackbird.toml"
WING = ["p9_tip", "p9_mid", "p4_tip", "p4_mid", "s2_tip", "manus", "wrist", "elbow", "shoulder"]
HIDDEN = range(50, 90)
ARM = [("humerus", "shoulder"), ("forearm", "elbow"), ("manus", "wrist")]


def cameras(session):
    """The [[camera]] tables of a session wingfit synth wrote (they come before its [markers])."""
    text = session.read_text()
    return text[text.index("[[camera]]") : text.index("[markers]")]


@pytest.fixture(scope="module")
def bird(tmp_path_factory):
    work = tmp_path_factory.mktemp("two_wings")
    right, left = work / "right", work / "left"
    common = ["--generator", "independent", "--no-footage", "--progress", "none"]
    wingfit("synth", "--rig", RIG, "--out", right, *common)
    wingfit("synth", "--rig", RIG, "--out", left, "--side", "mirrored", "--seed", "2", "--frequency", "11", *common)
    assert (right / "cal_dltCoefs.csv").read_bytes() == (left / "cal_dltCoefs.csv").read_bytes()
    both = work / "both"
    both.mkdir()
    (both / "cal_dltCoefs.csv").write_bytes((right / "cal_dltCoefs.csv").read_bytes())
    r = list(csv.reader(open(right / "trial_xypts.csv")))
    lrows = list(csv.reader(open(left / "trial_xypts.csv")))
    keep = [i for i, h in enumerate(lrows[0]) if not h.startswith("hip_")]
    hide = {i for i in keep if lrows[0][i].split("_cam")[0] in ("shoulder", "elbow", "wrist")}
    rows = [r[0] + ["L_" + lrows[0][i] for i in keep]]
    for k, (a, b) in enumerate(zip(r[1:], lrows[1:])):
        rows.append(a + [("NaN" if k in HIDDEN and i in hide else b[i]) for i in keep])
    with open(both / "trial_xypts.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    session = both / "session.toml"
    session.write_text(
        f'fps = 500\nunits = "m"\nup = "+z"\nrig = "{RIG}"\n\n[capture]\ndlt = "cal_dltCoefs.csv"\n'
        'xypts = "trial_xypts.csv"\nmax_gap = 30\nsmooth = 0.5\n\n' + cameras(right / "session.toml") + '[markers]\nhip = "hip"\n\n'
        "[wings.right]\n" + "".join(f'{w} = "{w}"\n' for w in WING) + "\n[wings.left]\n" + "".join(f'L_{w} = "{w}"\n' for w in WING)
    )
    fit = work / "fit"
    summary = wingfit("run", session, "--out", fit, "--progress", "none").stdout
    # The same wings fitted one at a time: the right from its own capture, the left from this
    # one's markers as a one-wing session (`mirror`, the left wing's points in [markers]).
    wingfit("run", right / "session.toml", "--out", work / "fit_right", "--progress", "none")
    one = both / "left_only.toml"
    text = session.read_text()
    one.write_text(text[: text.index("[wings.right]")].replace('rig = ', 'mirror = true\nrig = ') + "".join(f'L_{w} = "{w}"\n' for w in WING))
    wingfit("run", one, "--out", work / "fit_left", "--progress", "none")
    return {"work": work, "fit": fit, "summary": summary, "right": right, "left": left}


def test_the_captures_warnings_are_said_once(bird):
    # The cameras' images made too small for what they saw: a warning about the capture, which
    # both wings are fitted from, so said once and not again for the left wing.
    both = bird["work"] / "both"
    small = both / "small_images.toml"
    small.write_text((both / "session.toml").read_text().replace("image_size = [1280, 1024]", "image_size = [640, 512]"))
    err = wingfit("run", small, "--out", bird["work"] / "fit_small", "--progress", "none").stderr
    said = [line for line in err.splitlines() if "outside its 640x512 image" in line]
    # One per camera, none again as the left wing's.
    assert len(said) == 2 and not any("left wing" in line for line in said), err


def rms(fit_joints, truth, frames):
    t = read_joints(truth)
    return {j: float(np.sqrt(np.mean([np.sum((np.array(fit_joints[k][j]) - np.array(t[k][j])) ** 2) for k in frames]))) for _, j in ARM}


def test_each_wing_is_fitted_on_its_own(bird):
    fit, work = bird["fit"], bird["work"]
    report = json.loads((fit / "report.json").read_text())
    other = json.loads((fit / "left_wing" / "report.json").read_text())
    assert report["side"] == "right" and other["side"] == "left"
    assert report["other_wing"] == {"side": "left", "folder": "left_wing", "fitted_frames": other["fitted_frames"]}
    assert "right wing:" in bird["summary"] and "left wing (in left_wing):" in bird["summary"]
    # The right wing's fit is the one-wing fit of its own capture, byte for byte: the left
    # wing's markers do not touch it.
    assert (fit / "joints.csv").read_bytes() == (work / "fit_right" / "joints.csv").read_bytes()
    # The left wing is fitted where its markers are, and not where they are hidden.
    rows = read_joints(fit / "left_wing" / "joints.csv")
    posed = set(posed_frames(rows))
    assert posed and not posed & set(HIDDEN), sorted(posed & set(HIDDEN))
    # Its folder stands on its own: its own manifest, and it exports and reports like any fit.
    assert "whole" in wingfit("check", fit / "left_wing").stdout
    wingfit("export", fit / "left_wing", "--out", work / "left_alone.glb")
    assert validate(work / "left_alone.glb")["issues"]["numErrors"] == 0
    # The left wing's fit is the one-wing fit of its markers, byte for byte.
    assert (fit / "left_wing" / "joints.csv").read_bytes() == (work / "fit_left" / "joints.csv").read_bytes()
    # And near its own wing's truth: a regression bound on wingfit's own independent generator,
    # not an accuracy claim (the glb test below shows it far from the right's mirror).
    frames = sorted(posed)
    own = rms(rows, bird["left"] / "truth_joints.csv", frames)
    print("left wing fitted from a two-wing session: RMS from its truth, mm", {j: round(v * 1e3, 2) for j, v in own.items()})
    assert max(own.values()) < 6e-3, own


def test_the_full_bird_has_both_fitted_wings_and_mirrors_only_where_one_is_missing(bird):
    fit = bird["fit"]
    out = bird["work"] / "bird.glb"
    wingfit("export", fit, "--bilateral", "fitted", "--out", out)
    issues = validate(out)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]
    doc, binary = read_glb(out)
    full = doc["scenes"][0]["extras"]["full_bird"]
    nodes = {n["name"]: n for n in doc["nodes"]}
    assert full["other_wing"] == "fitted" and full["mirrored_joints"] == []
    assert not any(nodes[f"{b}.L"]["extras"].get("estimated") for b, _ in ARM)
    right, left = read_joints(fit / "joints.csv"), read_joints(fit / "left_wing" / "joints.csv")
    body = read_body(fit / "body.csv")
    posed_right, posed_left = set(posed_frames(right)), set(posed_frames(left))
    gaps = sorted(posed_right - posed_left)
    assert gaps and full["mirrored_frames"] == [[gaps[0], gaps[-1]]] and set(gaps) <= set(HIDDEN), (gaps, full["mirrored_frames"])
    y_up = lambda p: np.array([p[0], -p[2], p[1]])  # glTF's Y up back to the capture's Z up
    on_fit, on_mirror, unlike = 0.0, 0.0, 0.0
    for k in sorted(posed_right)[::3]:
        heads = joint_heads(doc, binary, k / 500)
        b = body[k]
        o, n = b["reference"] + full["midline_left_m"] * b["left"], b["left"]
        for bone, joint in ARM:
            q = y_up(heads[f"{bone}.L"])
            p = y_up(heads[f"{bone}.R"])
            mirror = p - 2 * np.dot(p - o, n) * n
            if k in posed_left:
                on_fit = max(on_fit, float(np.abs(q - np.array(left[k][joint])).max()))
                unlike = max(unlike, float(np.linalg.norm(q - mirror)))
            else:
                on_mirror = max(on_mirror, float(np.abs(q - mirror).max()))
    print(f"full bird of two fits: left heads within {on_fit:.1e} m of left_wing/joints.csv, up to {unlike * 1e3:.0f} mm from the right wing's mirror image; mirrored in {len(gaps)} frames within {on_mirror:.1e} m")
    assert on_fit < 1e-6 and on_mirror < 1e-6, (on_fit, on_mirror)
    assert unlike > 0.01, unlike
    # At rest each shoulder sits where it does on the body bone (body.csv's frame) on average (the
    # fitted wing's over its posed frames, the other's over those both fits pose): the left one on
    # the left, not on the right one's place.
    rest = rest_globals(doc)

    def mean_on_body(rows, both):
        # forward, left, up: the rest pose's body axes are the capture's, glTF's Y up turns them.
        f, l, u = np.mean([[np.dot(np.array(rows[k]["shoulder"]) - body[k]["reference"], body[k][a]) for a in ("forward", "left", "up")] for k in both], axis=0)
        return np.array([f, u, -l])

    for name, rows, frames in (("humerus.R", right, posed_right), ("humerus.L", left, posed_right & posed_left)):
        gap = float(np.abs(rest[name][1] - mean_on_body(rows, sorted(frames))).max())
        assert gap < 1e-6, (name, gap)
    # The fitted left wing's vanes are a left wing's (the narrow vane leading), not the right's.
    vane_ratios(doc, binary, ("R", "L"))
    # Its surface rides its own joints: the vane tips at its own feather tips.
    surface = next(m for m in doc["meshes"] if m["name"] == "wing surface")["primitives"][0]
    spos = accessor(doc, binary, surface["attributes"]["POSITION"])
    names = [doc["nodes"][j]["name"] for j in doc["skins"][0]["joints"]]
    tips = [rest[f"{f}.L"][0][:, 1] * doc["nodes"][names.index(f"{f}.L")]["extras"]["length_m"] + rest[f"{f}.L"][1] for f in ("p9", "p4", "s2")]
    gap = max(float(np.linalg.norm(spos - t, axis=1).min()) for t in tips)
    assert gap < 1e-6, gap
    apart = float(np.linalg.norm(rest["humerus.R"][1] - rest["humerus.L"][1]))
    print(f"at rest the two shoulders are {apart * 1e3:.1f} mm apart, each on its mean place on the body")
    assert apart > 0.015, apart


def test_fitted_needs_a_fit_of_both_wings(bird):
    p = wingfit("export", bird["work"] / "fit_right", "--bilateral", "fitted", "--out", bird["work"] / "no.glb", check=False)
    assert p.returncode != 0 and "[wings.left] and [wings.right]" in p.stderr and "--bilateral mirror" in p.stderr, p.stderr
    assert not (bird["work"] / "no.glb").exists()


def test_the_usd_of_two_fits_says_how_the_other_wing_was_made(bird):
    from pxr import Usd

    out = bird["work"] / "bird.usda"
    wingfit("export", bird["fit"], "--format", "usda", "--bilateral", "fitted", "--out", out)
    stage = Usd.Stage.Open(str(out))
    root = stage.GetPrimAtPath("/Wing")
    assert root.GetAttribute("wingfit:otherWing").Get() == "fitted"
    frames = list(root.GetAttribute("wingfit:mirroredFrames").Get())
    left = read_joints(bird["fit"] / "left_wing" / "joints.csv")
    right = read_joints(bird["fit"] / "joints.csv")
    assert frames == sorted(set(posed_frames(right)) - set(posed_frames(left))) and frames


@pytest.mark.parametrize("line", BLENDER_LINES)
def test_the_add_ons_full_bird_imports_both_fitted_wings(bird, line, tmp_path):
    """The add-on's "Full bird" on a two-wing session exports `--bilateral fitted`: the left
    wing's bones follow its own fit, unflagged, and the scene's note says where it is mirrored."""
    frames = [20, 60, 120]
    out = run_blender_check(line, "blender_full_bird_check.py", "BIRD", tmp_path, bird["work"] / "both" / "session.toml", tmp_path, *frames)
    s = out["first"]
    assert s["import"] == ["FINISHED"] and len(s["bones"]) == 44
    assert s["estimated"] == {"tail": "drawn"}, s["estimated"]
    # A rig name finds the fitted (right) wing's bone, which carries joints.csv's status.
    assert s["rig_bones"] == {"body": "body", **{b: f"{b}.R" for b in ("humerus", "forearm", "manus", *(f"p{k}" for k in range(1, 10)), *(f"s{k}" for k in range(1, 10)))}}, s["rig_bones"]
    assert s["status"] == ["forearm.R", "humerus.R", "manus.R"], s["status"]
    note = s["full_bird"]
    assert "fitted to its own markers" in note and "in 40 frames" in note, note
    left = read_joints(tmp_path / "fit" / "left_wing" / "joints.csv")
    worst = max(abs(s["heads"][str(f)][f"{bone}.L"][k] - left[f][joint][k]) for f in (20, 120) for bone, joint in ARM for k in range(3))
    print(f"Blender {out['blender']}: the two-wing full bird's left heads within {worst:.1g} m of left_wing/joints.csv")
    assert worst < 1e-4, worst


def project(dlt, camera, p):
    """A point through one camera's 11 DLT coefficients (a column of the DLT file), in pixels."""
    l = dlt[:, camera]
    d = l[8] * p[0] + l[9] * p[1] + l[10] * p[2] + 1
    return ((l[0] * p[0] + l[1] * p[1] + l[2] * p[2] + l[3]) / d, (l[4] * p[0] + l[5] * p[1] + l[6] * p[2] + l[7]) / d)


def test_the_overlay_draws_both_fitted_wings(bird):
    """`wingfit overlay` over a fit of both wings draws and masks each wing from its own fit: from
    behind the bird (the rear camera), the left forearm's middle is in the two-wing mask and not
    in the mask of the right wing's one-wing fit, and the right forearm's is in both."""
    from PIL import Image

    work, fit, k = bird["work"], bird["fit"], 20
    session = work / "both" / "session.toml"
    wingfit("overlay", session, "--fit", fit, "--camera", "rear", "--frames", f"{k}..{k}", "--mask", "--no-footage", "--out", work / "ov_both")
    wingfit("overlay", bird["right"] / "session.toml", "--fit", work / "fit_right", "--camera", "rear", "--frames", f"{k}..{k}", "--mask", "--no-footage", "--out", work / "ov_right")
    dlt = np.array([[float(x) for x in r] for r in csv.reader(open(work / "both" / "cal_dltCoefs.csv"))])
    both = np.array(Image.open(work / "ov_both" / f"rear_mask_{k:05d}.png"))
    alone = np.array(Image.open(work / "ov_right" / f"rear_mask_{k:05d}.png"))

    def forearm_middle(joints):
        r = read_joints(joints)[k]
        u, v = project(dlt, 1, (np.array(r["elbow"]) + np.array(r["wrist"])) / 2)
        return round(v), round(u)  # the cameras' origin is top-left: rows are v

    right, left = forearm_middle(fit / "joints.csv"), forearm_middle(fit / "left_wing" / "joints.csv")
    print(f"overlay mask at the right forearm {both[right]} (one-wing {alone[right]}), at the left {both[left]} (one-wing {alone[left]})")
    assert both[right] > 128 and alone[right] > 128
    assert both[left] > 128 and alone[left] == 0


def test_the_other_wing_has_its_own_report_in_the_browser(bird, tmp_path):
    """`wingfit run` writes the other wing's report.html into its folder; in Chromium it shows that
    wing's report.json, with no console error and no request leaving the file."""
    from test_report import browse, browser_problems

    folder = bird["fit"] / "left_wing"
    report = json.loads((folder / "report.json").read_text())
    seen = browse(folder / "report.html", tmp_path / "shots")
    problems = browser_problems(seen, report)
    assert not problems, "\n".join(problems)
    assert "left wing" in (folder / "report.html").read_text()
