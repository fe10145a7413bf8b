"""Run with Blender's Python (bpy, any tested line): install the wingfit extension, import a session,
build a bird armature of other names, rolls, lengths and rest pose, retarget the take onto it, and
export and play the take in slow motion; report, as JSON on a line starting "RETARGET ", what the
tests check.

    python blender_retarget_check.py SESSION.toml WORK_DIR
"""

import json
import math
import pathlib
import sys
import time

import bpy
from blender_install import install_addon
from mathutils import Matrix, Vector

session, work = sys.argv[1], pathlib.Path(sys.argv[2])
out = {"blender": ".".join(map(str, bpy.app.version))}

bpy.ops.wm.read_factory_settings(use_empty=True)
addon = install_addon(work)
rt = addon.retarget
out["import"] = list(bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "fit")))
scene = bpy.context.scene
source = next(o for o in scene.objects if o.type == "ARMATURE")
out["source_bones"] = [b.name for b in source.data.bones]
lengths = {b.name: b.length for b in source.data.bones}


def length(kind):
    """The fit's length of a bone by its kind (the fit's names may carry a side suffix)."""
    return next(v for n, v in lengths.items() if rt.canonical(n) and rt.canonical(n)[0] == kind)


# The user's bird: other names, every bone rolled 90 degrees, 1.3 times as long, the wing folded
# (humerus back, forearm forward, hand back) where the fit's rest pose is spread, a left wing
# too, bones that are not the wing's, and an object turned and moved away from the fit.
data = bpy.data.armatures.new("my bird")
target = bpy.data.objects.new("my bird", data)
scene.collection.objects.link(target)
target.location = (0.3, -0.2, 0.1)
target.rotation_euler = (math.radians(10), 0.0, math.radians(30))
bpy.context.view_layer.objects.active = target
bpy.ops.object.mode_set(mode="EDIT")
eb = data.edit_bones
ROLL = math.pi / 2
SCALE = 1.3


def bone(name, head, direction, size, parent=None, connect=False):
    b = eb.new(name)
    b.head = Vector(head)
    b.tail = b.head + Vector(direction).normalized() * size
    b.roll = ROLL
    if parent:
        b.parent = eb[parent]
        b.use_connect = connect
    return b


bone("Torso", (0, 0, 0), (0, 1, 0), 0.06)
bone("Head", (0, 0.06, 0), (0, 1, 0.3), 0.02, "Torso")
for side, x in (("R", 1), ("L", -1)):
    up = bone(f"UpperArm.{side}", (0.01 * x, 0.045, 0.01), (x, -0.8, 0.1), SCALE * length("humerus"), "Torso")
    low = bone(f"LowerArm.{side}", up.tail, (-0.3 * x, 1, 0), SCALE * length("forearm"), up.name, True)
    bone(f"Hand.{side}", low.tail, (0.4 * x, -1, 0.05), SCALE * length("manus"), low.name, True)
for k in range(1, 10):
    hand, low = eb["Hand.R"], eb["LowerArm.R"]
    bone(f"Primary_{k:02d}.R", hand.head + (hand.tail - hand.head) * (k / 10), (0.6 - 0.05 * k, -1, 0), SCALE * length(f"p{k}"), "Hand.R")
    bone(f"Secondary_{k:02d}.R", low.head + (low.tail - low.head) * (k / 10), (0.8, -1, 0.02 * k), SCALE * length(f"s{k}"), "LowerArm.R")
bpy.ops.object.mode_set(mode="OBJECT")
# Each rotation mode a rig may use, so every kind of key is written.
target.pose.bones["Hand.R"].rotation_mode = "XYZ"
target.pose.bones["UpperArm.R"].rotation_mode = "AXIS_ANGLE"
target.pose.bones["Primary_05.R"].rotation_mode = "ZXY"
out["target_lengths"] = {b.name: b.length for b in data.bones}

# Names the matcher must read, and names it must leave alone.
names = [
    "UpperArm.R", "upper_arm_L", "mixamorig:LeftArm", "mixamorig:RightForeArm", "lowerarm.l", "ulna_R", "hand.R",
    "carpometacarpus.L", "Manus", "Primary_01.R", "prim1", "primary_1", "P09_L", "sec_3.R", "Secondary_09.R",
    "humerus.R", "p1.R", "s9.L", "body", "root", "Torso", "spine", "shoulder.R", "Head", "Tail", "Arm",
]
out["canonical"] = {n: rt.canonical(n) for n in names}
out["canonical"] = {n: list(c) if c else None for n, c in out["canonical"].items()}


def frames_keyed(obj):
    return sorted({int(round(k.co[0])) for fc in addon.capture_import.fcurves_of(obj) for k in fc.keyframe_points})


def bones_keyed(obj):
    return sorted({fc.data_path.split('"')[1] for fc in addon.capture_import.fcurves_of(obj) if fc.data_path.startswith("pose.bones")})


def world_axes(obj, pb):
    m = obj.matrix_world @ pb.matrix
    r = m.to_3x3().normalized()
    return Vector(r.col[1]).normalized(), Vector(r.col[2]).normalized(), m.translation.copy(), ((obj.matrix_world @ pb.tail) - (obj.matrix_world @ pb.head))


def angle_deg(a, b):
    """The angle between two vectors, in double precision (mathutils' own is float32's acos,
    blind below about 0.02 degrees)."""
    a, b = [float(x) for x in a], [float(x) for x in b]
    cross = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return math.degrees(math.atan2(math.sqrt(sum(c * c for c in cross)), sum(x * y for x, y in zip(a, b))))


def follow(pairs, frames):
    """Per mapped bone: the worst angle (degrees) between the target's head-to-tail direction and
    the wingfit bone's over the frames; the spread of its roll about that direction relative to
    the wingfit bone's +Z; its world length's worst change; and the body's travel against the root's."""
    worst, rolls, stretch, travel = {}, {}, {}, []
    first = None
    for f in frames:
        scene.frame_set(f)
        for s, t in pairs:
            ys, zs, hs, vs = world_axes(source, source.pose.bones[s])
            _, zt, ht, vt = world_axes(target, target.pose.bones[t])
            a = angle_deg(vs, vt)
            worst[t] = max(worst.get(t, 0.0), a)
            roll = math.degrees(math.atan2(zs.cross(zt).dot(ys), zs.dot(zt)))
            rolls.setdefault(t, []).append(roll)
            rest = target.data.bones[t].length * target.matrix_world.to_scale()[0]
            stretch[t] = max(stretch.get(t, 0.0), abs(vt.length - rest))
            if t == "Torso":
                if first is None:
                    first = (hs, ht)
                travel.append(((hs - first[0]) - (ht - first[1])).length)
    spread = {}
    for t, r in rolls.items():
        # Unwrapped about the first frame's roll.
        d = [((x - r[0] + 180) % 360) - 180 for x in r]
        spread[t] = max(d) - min(d)
    return {"worst_deg": worst, "roll_spread_deg": spread, "length_change_m": stretch, "travel_error_m": max(travel) if travel else None}


def attempt(op, **kw):
    try:
        return {"result": list(op(**kw)), "error": None}
    except RuntimeError as e:
        return {"result": ["CANCELLED"], "error": str(e)}


# The whole take, auto-matched.
bpy.context.view_layer.objects.active = target
target.select_set(True)
t0 = time.perf_counter()
out["bake"] = attempt(bpy.ops.object.wingfit_retarget, span="TAKE")
out["bake_seconds"] = time.perf_counter() - t0
auto = json.loads(target[rt.MAP_PROPERTY])
out["auto_map"] = auto
pairs = rt.resolve(auto, source, target, rt.fit_side(bpy.context))
out["take_action"] = target.animation_data.action.name
out["take_frames"] = frames_keyed(target)
out["scene_frames"] = [scene.frame_start, scene.frame_end]
out["take"] = follow(pairs, range(scene.frame_start, scene.frame_end + 1))
out["constraints"] = sum(len(pb.constraints) for pb in target.pose.bones)
take_action = target.animation_data.action

# The preset round trip: save, edit one entry (the humerus onto the left wing's upper arm, under
# the suffixed name the fit's bones are about to get), load, bake one wingbeat.
preset = work / "map.json"
out["save"] = attempt(bpy.ops.object.wingfit_retarget_save_preset, filepath=str(preset))
saved = json.loads(preset.read_text())
out["saved_map"] = dict(saved["map"])
humerus = next(s for s in saved["map"] if rt.canonical(s)[0] == "humerus")
saved["map"].pop(humerus)
saved["map"]["humerus.R"] = "UpperArm.L"
edited = work / "map_edited.json"
edited.write_text(json.dumps(saved))
out["load"] = attempt(bpy.ops.object.wingfit_retarget_load_preset, filepath=str(edited))
out["loaded_map"] = json.loads(target[rt.MAP_PROPERTY])
out["cycle_bake"] = attempt(bpy.ops.object.wingfit_retarget, span="CYCLE", cycle=1)
cycles = json.loads((work / "fit" / "report.json").read_text())["wingbeats"]["cycles"]
out["cycle"] = [cycles[0]["start_frame"], cycles[0]["end_frame"]]
out["cycle_action"] = target.animation_data.action.name
out["cycle_frames"] = frames_keyed(target)
out["cycle_bones"] = bones_keyed(target)
out["take_action_kept"] = take_action.name in bpy.data.actions and take_action.use_fake_user
# A bone that lost its wingfit bone but carries mapped ones is keyed at rest: the action alone
# decides where its children's heads are.
held = []
for f in range(out["cycle"][0], out["cycle"][1] + 1):
    scene.frame_set(f)
    basis = target.pose.bones["UpperArm.R"].matrix_basis
    held.append(max(abs(basis[i][j] - (i == j)) for i in range(4) for j in range(4)))
out["held_at_rest"] = max(held)
edited_pairs = rt.resolve(out["loaded_map"], source, target, rt.fit_side(bpy.context))
out["cycle_follow"] = follow(edited_pairs, range(out["cycle"][0], out["cycle"][1] + 1))

# Mistakes: a preset naming a bone the target lacks, a map property edited by hand to one.
bad = work / "map_bad.json"
saved["map"]["humerus.R"] = "Wing_Upper.R"
bad.write_text(json.dumps(saved))
before = target[rt.MAP_PROPERTY]
out["bad_load"] = attempt(bpy.ops.object.wingfit_retarget_load_preset, filepath=str(bad))
out["bad_load_kept_map"] = target[rt.MAP_PROPERTY] == before
manus = next(s for s in auto if rt.canonical(s)[0] == "manus")
target[rt.MAP_PROPERTY] = json.dumps({**auto, manus: "Claw.R"})
out["bad_bake"] = attempt(bpy.ops.object.wingfit_retarget, span="TAKE")
target[rt.MAP_PROPERTY] = before
notpreset = work / "not_preset.json"
notpreset.write_text(json.dumps({"humerus": "UpperArm.R"}))
out["not_preset_load"] = attempt(bpy.ops.object.wingfit_retarget_load_preset, filepath=str(notpreset))

# Slow motion through File > Export > Wing clip: the preset's default slow-down, one of the
# user's, an aliasing one refused with the binary's message, and the same allowed.
exports = {}
for name, kw in {
    "slow24": {"clip": "LOOP", "speed": "SLOW24"},
    "slow30x10": {"clip": "LOOP", "speed": "SLOW30", "time_scale": 10.0},
    "take25": {"clip": "TAKE", "speed": "SLOW25"},
    "alias": {"clip": "LOOP", "speed": "SLOW24", "time_scale": 1.0},
    "alias_allowed": {"clip": "LOOP", "speed": "SLOW24", "time_scale": 1.0, "allow_alias": True},
}.items():
    path = work / f"{name}.glb"
    exports[name] = {**attempt(bpy.ops.export_scene.wingfit_clip, filepath=str(path), **kw), "path": str(path), "written": path.exists()}
out["exports"] = exports

# Slow-motion playback: the scene's rate changes, the frames do not.
scene.frame_set(30)
head = list(source.matrix_world @ source.pose.bones[pairs[1][0]].head)
out["playback"] = {}
for speed in ("SLOW25", "SLOW24", "REAL"):
    r = attempt(bpy.ops.scene.wingfit_playback, speed=speed)
    scene.frame_set(30)
    out["playback"][speed] = {
        **r,
        "fps": scene.render.fps / scene.render.fps_base,
        "time": scene["wingfit_time"],
        "range": [scene.frame_start, scene.frame_end],
        "head_moved_m": (Vector(head) - source.matrix_world @ source.pose.bones[pairs[1][0]].head).length,
    }
print("RETARGET " + json.dumps(out))
