"""Retargeting the imported take onto an armature of one's own (blender_addon/retarget.py), and
the slow-motion export and playback, through the installed extension in bpy on every Blender line
of the matrix (conftest.BLENDER_LINES): one Blender process per line, blender_retarget_check.py,
whose report these tests read.

The target bird has other names (UpperArm.R, Primary_01.R, ...), every bone rolled 90 degrees,
bones 1.3 times the fit's, a folded wing where the fit's rest pose is spread, a left wing, bones
that are not the wing's, three rotation modes, and an object moved and turned away from the fit."""

import json
import re
import struct

import pytest

from conftest import BLENDER_LINES, ROOT, run_blender_check
from test_gltf import validate

SAMPLE = ROOT / "examples" / "sample"
# What each fit bone (without the side suffix the fit's bones may carry) auto-matches on the
# test's bird.
EXPECTED = {
    "root": "Torso",
    "body": "Torso",
    "humerus": "UpperArm.R",
    "forearm": "LowerArm.R",
    "manus": "Hand.R",
    **{f"p{k}": f"Primary_{k:02d}.R" for k in range(1, 10)},
    **{f"s{k}": f"Secondary_{k:02d}.R" for k in range(1, 10)},
}


def base(name):
    return re.sub(r"[._][LR]$", "", name)


@pytest.fixture(scope="module", params=BLENDER_LINES)
def retarget(request, tmp_path_factory):
    line = request.param
    work = tmp_path_factory.mktemp(f"retarget-{line}")
    out = run_blender_check(line, "blender_retarget_check.py", "RETARGET", work, SAMPLE / "session.toml", work)
    assert out["import"] == ["FINISHED"]
    return work, out


def test_retarget_names_are_matched_with_sides_and_synonyms(retarget):
    _, out = retarget
    c = {n: tuple(v) if v else None for n, v in out["canonical"].items()}
    want = {
        "UpperArm.R": ("humerus", "R"),
        "upper_arm_L": ("humerus", "L"),
        "mixamorig:LeftArm": ("humerus", "L"),
        "mixamorig:RightForeArm": ("forearm", "R"),
        "lowerarm.l": ("forearm", "L"),
        "ulna_R": ("forearm", "R"),
        "hand.R": ("manus", "R"),
        "carpometacarpus.L": ("manus", "L"),
        "Manus": ("manus", None),
        "Primary_01.R": ("p1", "R"),
        "prim1": ("p1", None),
        "primary_1": ("p1", None),
        "P09_L": ("p9", "L"),
        "sec_3.R": ("s3", "R"),
        "Secondary_09.R": ("s9", "R"),
        "humerus.R": ("humerus", "R"),
        "p1.R": ("p1", "R"),
        "s9.L": ("s9", "L"),
        "body": ("body", None),
        "root": ("body", None),
        "Torso": ("body", None),
        "Arm": ("humerus", None),
    }
    for name, (kind, side) in want.items():
        assert c[name] is not None and c[name][:2] == (kind, side), (name, c[name])
    for name in ("spine", "shoulder.R", "Head", "Tail"):
        assert c[name] is None, (name, c[name])
    # Of a rig with both, `body` is the body, before a root that may be a control bone.
    assert c["body"][2] < c["root"][2]


def test_retarget_auto_matches_every_wing_bone_on_the_fits_side(retarget):
    _, out = retarget
    assert out["bake"] == {"result": ["FINISHED"], "error": None}
    assert len(out["source_bones"]) == 22
    assert out["auto_map"] == {s: EXPECTED[base(s)] for s in out["source_bones"]}


def test_retarget_bones_follow_the_wingfit_bones_on_every_frame(retarget):
    """Every mapped bone's head-to-tail direction is its wingfit bone's on every frame of the
    take, its roll about that direction keeps one angle to the wingfit bone's +Z (its own rest
    roll), it keeps its length, the body travels as the fit's root does, and no constraint is
    left on the rig."""
    _, out = retarget
    take = out["take"]
    assert sorted(take["worst_deg"]) == sorted(EXPECTED[base(s)] for s in out["source_bones"])
    worst = max(take["worst_deg"].values())
    print(f"Blender {out['blender']}: retargeted take, worst angle between a baked bone and its wingfit bone {worst:.5f} deg over frames {out['scene_frames']}; roll spread {max(take['roll_spread_deg'].values()):.5f} deg; bake {out['bake_seconds']:.2f} s")
    assert worst < 1.0, take["worst_deg"]
    assert max(take["roll_spread_deg"].values()) < 1.0, take["roll_spread_deg"]
    # The rig's own lengths (1.3 times the fit's): a rotation, not a stretch.
    assert max(take["length_change_m"].values()) < 1e-5, take["length_change_m"]
    assert take["travel_error_m"] < 1e-5
    assert out["constraints"] == 0


def test_retarget_keys_a_new_action_named_after_the_take(retarget):
    _, out = retarget
    assert out["take_action"] == "sample on my bird"
    first, last = out["scene_frames"]
    assert out["take_frames"] == list(range(first, last + 1))


def test_retarget_preset_round_trips_and_its_edit_is_used(retarget):
    """Saved, edited (the humerus onto the left upper arm, under the suffixed name `humerus.R`),
    loaded and baked over one wingbeat: the edit is the map, and the left upper arm follows."""
    work, out = retarget
    assert out["save"]["result"] == ["FINISHED"] and out["load"]["result"] == ["FINISHED"]
    assert out["saved_map"] == out["auto_map"]
    saved = json.loads((work / "map.json").read_text())
    assert saved["format"] == "wingfit retarget map" and saved["version"] == 1 and saved["target"] == "my bird"
    humerus = next(s for s in out["auto_map"] if base(s) == "humerus")
    assert out["loaded_map"]["humerus.R"] == "UpperArm.L"
    assert {k: v for k, v in out["loaded_map"].items() if k != "humerus.R"} == {k: v for k, v in out["auto_map"].items() if k != humerus}
    follow = out["cycle_follow"]
    assert "UpperArm.L" in follow["worst_deg"] and "UpperArm.R" not in follow["worst_deg"]
    assert max(follow["worst_deg"].values()) < 1.0, follow["worst_deg"]
    # The right upper arm, no longer mapped, still carries the forearm: keyed, at rest on its parent.
    assert "UpperArm.R" in out["cycle_bones"] and out["held_at_rest"] < 1e-6
    assert "Hand.L" not in out["cycle_bones"] and "Head" not in out["cycle_bones"]


def test_retarget_one_cycle_keys_exactly_its_frames(retarget):
    _, out = retarget
    assert out["cycle_bake"] == {"result": ["FINISHED"], "error": None}
    start, end = out["cycle"]
    assert out["cycle_frames"] == list(range(start, end + 1))
    assert out["cycle_action"] == "sample cycle 1 on my bird"
    # The take's action is not lost to the new one.
    assert out["take_action_kept"]


def test_retarget_a_bone_the_rig_lacks_is_an_error_report(retarget):
    _, out = retarget
    for key, bone in (("bad_load", "Wing_Upper.R"), ("bad_bake", "Claw.R")):
        e = out[key]
        assert e["result"] == ["CANCELLED"] and e["error"], (key, e)
        assert f"'{bone}'" in e["error"] and "my bird does not have" in e["error"] and "Traceback" not in e["error"], e["error"]
    # A refused preset leaves the map as it was.
    assert out["bad_load_kept_map"]
    e = out["not_preset_load"]["error"]
    assert "not a wingfit retarget preset" in e and "Traceback" not in e


def animation_times(path):
    """(key count, first, last time) of a glb's longest sampler input."""
    data = path.read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    j = json.loads(data[20 : 20 + n])
    inputs = [j["accessors"][s["input"]] for a in j["animations"] for s in a["samplers"]]
    longest = max(inputs, key=lambda a: a["count"])
    return longest["count"], longest["min"][0], longest["max"][0]


def test_slow_motion_export_is_n_times_longer_at_the_presets_rate(retarget):
    """The dialog's presets: 24 fps with the default slow-down (capture fps / 24, each captured
    frame once), 30 fps ten times slower, and the whole take at 25 fps (20 times): each clip lasts
    N times the capture's span and is keyed at the preset's rate; each is a valid glTF."""
    work, out = retarget
    cycle = json.loads((work / "fit" / "report.json").read_text())["wingbeats"]["cycles"][0]
    span = (cycle["end_frame"] - cycle["start_frame"]) / 500
    first, last = out["scene_frames"]
    for name, n, rate, seconds in (("slow24", 500 / 24, 24, span), ("slow30x10", 10, 30, span), ("take25", 20, 25, (last - first) / 500)):
        e = out["exports"][name]
        assert e["result"] == ["FINISHED"] and e["written"], (name, e)
        count, t0, t1 = animation_times(work / f"{name}.glb")
        assert abs((t1 - t0) - n * seconds) <= 1.0 / rate, (name, t1 - t0, n * seconds)
        assert abs(count - (round(n * seconds * rate) + 1)) <= 1, (name, count)
        issues = validate(work / f"{name}.glb")["issues"]
        assert issues["numErrors"] == 0, (name, issues["messages"][:5])


def test_export_of_an_aliasing_rate_is_the_binarys_error_report(retarget):
    _, out = retarget
    e = out["exports"]["alias"]
    assert e["result"] == ["CANCELLED"] and not e["written"]
    assert "wingbeat rate (12.82 Hz)" in e["error"] and "--allow-alias" in e["error"] and "Traceback" not in e["error"], e["error"]
    allowed = out["exports"]["alias_allowed"]
    assert allowed["result"] == ["FINISHED"] and allowed["written"]


def test_slow_motion_playback_changes_the_rate_not_the_frames(retarget):
    _, out = retarget
    p = out["playback"]
    for speed, fps in (("SLOW25", 25), ("SLOW24", 24), ("REAL", 500)):
        assert p[speed]["result"] == ["FINISHED"]
        assert abs(p[speed]["fps"] - fps) < 1e-9, (speed, p[speed]["fps"])
        assert p[speed]["range"] == out["scene_frames"] and p[speed]["head_moved_m"] < 1e-9
    assert "20 times slower" in p["SLOW25"]["time"] and "20.8 times slower" in p["SLOW24"]["time"]
    assert "slower" not in p["REAL"]["time"]
