"""Run with Blender's Python (bpy, any tested line): install the wingfit extension from its folder, import a
session with it, and report, as JSON on a line starting "ADDON ", what the tests check.

    python blender_addon_check.py SESSION.toml WORK_DIR FRAME [FRAME ...]
"""

import json
import pathlib
import sys

import bpy
from blender_install import BINARY, install_addon

session, work, frames = sys.argv[1], pathlib.Path(sys.argv[2]), [int(f) for f in sys.argv[3:]]
out = {"blender": ".".join(map(str, bpy.app.version))}

bpy.ops.wm.read_factory_settings(use_empty=True)
addon = install_addon(work)
module = addon.__name__
out["module"] = module

result = bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "fit"))
out["import"] = list(result)
scene = bpy.context.scene
out["scene"] = {"fps": scene.render.fps / scene.render.fps_base, "start": scene.frame_start, "end": scene.frame_end, "time": scene.get("wingfit_time")}
armatures = [o for o in scene.objects if o.type == "ARMATURE"]
out["armatures"] = [a.name for a in armatures]
cams = addon.compositing.wingfit_cameras(scene)
out["cameras"] = {c.data["wingfit_camera"]: list(c.data["wingfit_resolution"]) for c in cams}
markers = [o for o in scene.objects if o.type == "EMPTY" and "wingfit_provenance_runs" in o]
out["markers"] = {m.name: json.loads(m["wingfit_provenance_runs"]) for m in markers}
arm = armatures[0]
# Bones by the rig's name (the exporter's names carry the side, `humerus.R`).
rig = addon.capture_import.rig_bones(arm)
ARM = ("humerus", "forearm", "manus")


def heads_at(f):
    scene.frame_set(f)
    return {b: list(arm.matrix_world @ arm.pose.bones[rig[b]].head) for b in ARM}


heads = {}
filled = {}
status = {}
for f in frames:
    heads[f] = heads_at(f)
    filled[f] = {m.name: m["wingfit_filled"] for m in markers}
    status[f] = {b: arm.pose.bones[rig[b]]["wingfit_status"] for b in ARM}
out["heads"] = heads
out["filled"] = filled
out["bone_status"] = status
out["bone_status_runs"] = {b: json.loads(arm.pose.bones[rig[b]]["wingfit_status_runs"]) for b in ARM}
out["rig_bones"] = rig
# The rest pose in the scene's axes: each bone's head, tail and +Z (roll) direction.
rest = {}
for b in arm.data.bones:
    m = arm.matrix_world @ b.matrix_local
    rest[b.name] = {"head": list(m.translation), "y": list(m.to_3x3().col[1].normalized()), "z": list(m.to_3x3().col[2].normalized()), "parent": b.parent.name if b.parent else None}
out["rest"] = rest
out["status_codes"] = json.loads(arm["wingfit_status_codes"])
out["bone_lengths"] = {b.name: b.length for b in arm.data.bones}
out["bone_collections"] = {c.name: sorted(b.name for b in c.bones) for c in arm.data.collections}
out["custom_shapes"] = [pb.name for pb in arm.pose.bones if pb.custom_shape is not None]
out["collections"] = [c.name for c in bpy.data.collections]
ad = arm.animation_data


def nla():
    return {
        "active_action": ad.action.name if ad.action else None,
        "tracks": [
            {"name": t.name, "mute": t.mute, "strips": [{"name": s.name, "action": s.action.name, "frame": [s.frame_start, s.frame_end], "action_frames": [s.action_frame_start, s.action_frame_end]} for s in t.strips]}
            for t in ad.nla_tracks
        ],
    }


def timeline_markers():
    return sorted([m.name, m.frame] for m in scene.timeline_markers)


out["nla"] = nla()
out["timeline_markers"] = timeline_markers()
# The sample's joints are all fitted: a joints.csv with estimated ones, for the bones' runs.
gapped = work / "gapped_joints.csv"
cols = [f"{j}_{a}" for j in ("shoulder", "elbow", "wrist", "manus_tip") for a in "xyz"]
statuses = ["fitted,fitted,fitted,fitted"] * 3 + ["fitted,carried,fitted,fitted"] * 2 + ["fitted,fitted,fitted,unfitted"]
gapped.write_text(
    ",".join(["frame", "time", *cols, "shoulder_status", "elbow_status", "wrist_status", "manus_tip_status"])
    + "\n"
    + "".join(f"{f},{f / 500},{','.join(['0'] * 12)},{st}\n" for f, st in enumerate(statuses))
)
out["gapped_bone_status_runs"] = addon.capture_import.bone_status_runs(gapped)

# Renders from the side camera: the marker dots, the bones, the feathers and the wing surface, each alone
# (flat white on a transparent film, no compositing), and the composite over the footage.
side = next(c for c in cams if c.data["wingfit_camera"] == "side")
layers = {
    "dots": lambda o: o.name.startswith("dot "),
    "bones": lambda o: o.name == "wing bones",
    "feathers": lambda o: o.name == "wing feathers",
    "surface": lambda o: o.name == "wing surface",
}
renders = {}
# The overlay leaves the scene as it was: an animator's own settings, each unlike what the
# overlay sets, are all still there after it renders, and no scene or node group of its own is
# left behind.
comp = addon.compositing
# The compositor's switch: a node group on the scene from 5.0, a tree in the scene before.
compositor = {"compositing_node_group": None} if comp.COMPOSITOR_GROUP else {"use_nodes": False, "node_tree": None}
mine = {
    "camera": None,
    "frame_current": 7,
    "render.resolution_x": 1000,
    "render.resolution_y": 800,
    "render.pixel_aspect_x": 2.0,
    "render.engine": comp.EEVEE,
    "render.film_transparent": False,
    "render.filepath": "//mine_",
    "render.use_compositing": False,
    "render.image_settings.file_format": "JPEG",
    "render.image_settings.color_mode": "RGB",
    "view_settings.view_transform": "AgX",
    "display.shading.light": "STUDIO",
    "display.shading.color_type": "MATERIAL",
    **compositor,
}


def resolve(path):
    *parents, name = path.split(".")
    owner = scene
    for p in parents:
        owner = getattr(owner, p)
    return owner, name


def snapshot():
    kept = {path: str(getattr(*resolve(path))) for path in mine}
    kept["scenes"] = str(sorted(s.name for s in bpy.data.scenes))
    kept["node groups"] = str(sorted(g.name for g in bpy.data.node_groups))
    kept["wingfit_applied_camera"] = str(scene.get("wingfit_applied_camera"))
    return kept


imported = {path: getattr(*resolve(path)) for path in mine}
rear = next(c for c in cams if c.data["wingfit_camera"] == "rear")
scene.camera = rear
bpy.context.view_layer.update()
mine["camera"] = rear
for path, value in mine.items():
    # node_tree is read-only: None already, the scene never having had its compositor on.
    if path != "node_tree":
        setattr(*resolve(path), value)
scene.frame_set(7)
before = snapshot()
# The composite, as the import left the scene but for those settings.
renders["composite"] = comp.render_frames(scene, side, work / "composite", frames, footage=True)
out["scene_kept"] = {"before": before, "after": snapshot()}
bpy.context.view_layer.update()
out["resolution_kept_after_update"] = [scene.render.resolution_x, scene.render.resolution_y]
for path, value in imported.items():
    if path != "node_tree":
        setattr(*resolve(path), value)
scene.frame_set(imported["frame_current"])
# A preview at 25%: the footage is scaled to the render, not cropped.
scene.render.resolution_percentage = 25
out["preview"] = comp.render_frames(scene, side, work / "preview", frames[2:3], footage=True)
out["percentage_kept"] = scene.render.resolution_percentage
scene.render.resolution_percentage = 100
for layer, keep in layers.items():
    for o in scene.objects:
        if o.type == "MESH":
            o.hide_render = not keep(o)
    renders[layer] = addon.compositing.render_frames(scene, side, work / layer, frames, footage=False)
out["renders"] = renders

# The binary's clip exporter, through the add-on: one looping wingbeat.
out["export"] = list(bpy.ops.export_scene.wingfit_clip(filepath=str(work / "loop.glb"), clip="LOOP"))
out["export_description"] = bpy.ops.export_scene.wingfit_clip.get_rna_type().description

# Movie Clip tracks from the sample's xypts (camera 1), to xypts, and back into another clip.
tracks = addon.tracks
xy = pathlib.Path(session).parent / "trial_xypts.csv"
first = pathlib.Path(session).parent / "footage" / "side" / "00000.png"
clip = bpy.data.movieclips.load(str(first))
clip2 = bpy.data.movieclips.load(str(first), check_existing=False)
out["clip_size"] = list(clip.size)
out["tracks_in"] = tracks.tracks_from_xypts(str(xy), clip, 1)
tracks.write_xypts(str(work / "tracks_xypts.csv"), [clip])
tracks.tracks_from_xypts(str(work / "tracks_xypts.csv"), clip2, 1)
worst_co, compared = 0.0, 0
for t in clip.tracking.tracks:
    t2 = clip2.tracking.tracks[t.name]
    for m in t.markers:
        m2 = t2.markers.find_frame(m.frame, exact=True)
        worst_co = max(worst_co, abs(m.co[0] - m2.co[0]), abs(m.co[1] - m2.co[1]))
        compared += 1
out["tracks_round_trip"] = {"markers": compared, "worst_co_difference": worst_co}
out["tracks_xypts"] = str(work / "tracks_xypts.csv")

# User mistakes come back as reports carrying the binary's message (bpy raises them as
# RuntimeError in a script), never as tracebacks from the add-on.
errors = {}
prefs = bpy.context.preferences.addons[module].preferences
prefs.binary = "/nonexistent/wingfit"
try:
    bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "fit2"))
except RuntimeError as e:
    errors["missing binary"] = str(e)
prefs.binary = BINARY
bad = work / "bad_session.toml"
bad.write_text("fps = -1\nunits = \"m\"\nup = \"+z\"\n\n[capture]\nxyzpts = \"none.csv\"\n")
try:
    bpy.ops.import_scene.wingfit_session(filepath=str(bad), fit_dir=str(work / "fit3"))
except RuntimeError as e:
    errors["bad session"] = str(e)
out["errors"] = errors
out["render_resolution"] = [scene.render.resolution_x, scene.render.resolution_y]

# Each camera keeps its own resolution, applied when it becomes the scene's camera: give the rear
# camera another size, make it active, and let the scene update.
rear = next(c for c in cams if c.data["wingfit_camera"] == "rear")
rear.data["wingfit_resolution"] = [640, 512]
scene.camera = rear
bpy.context.view_layer.update()
out["resolution_after_switch"] = [scene.render.resolution_x, scene.render.resolution_y]
scene.camera = side
bpy.context.view_layer.update()
out["resolution_after_switch_back"] = [scene.render.resolution_x, scene.render.resolution_y]
rear.data["wingfit_resolution"] = [1280, 1024]

# The animator's own layers over the take: a track "my edits" with a strip keying a feather's
# rotation, and an action "my tweak" in the armature's slot keying another feather (feathers, so
# that the arm's heads still follow joints.csv).
ci = addon.capture_import


def key_rotation(name, bone, keys):
    """A new action in the armature's slot keying `bone`'s rotation at each (frame, quaternion)."""
    action = bpy.data.actions.new(name)
    ad.action = action
    pb = arm.pose.bones[bone]
    for frame, q in keys:
        pb.rotation_quaternion = q
        pb.keyframe_insert("rotation_quaternion", frame=frame)
    return action


EDIT_BONE, TWEAK_BONE = rig["p9"], rig["s1"]
edits = key_rotation("my edits", EDIT_BONE, [(10, (0.9, 0.3, 0.0, 0.0)), (40, (0.8, 0.0, 0.4, 0.0))])
ad.action = None
layer = ad.nla_tracks.new(prev=ad.nla_tracks["wingfit take"])
layer.name = "my edits"
layer.strips.new("my edits", 10, edits)
key_rotation("my tweak", TWEAK_BONE, [(20, (0.7, 0.0, 0.0, 0.5))])


def layers():
    """The two layers' keys, and the rotations they give their bones at frames 10 and 20."""
    strip = ad.nla_tracks["my edits"].strips[0]
    curves = {"my edits": ci.action_fcurves(strip.action, getattr(strip, "action_slot", None)), "my tweak": ci.fcurves_of(arm)}
    keys = {name: [[fc.data_path, fc.array_index, [list(k.co) for k in fc.keyframe_points]] for fc in fcs] for name, fcs in curves.items()}
    posed = {}
    for f, bone in ((10, EDIT_BONE), (20, TWEAK_BONE)):
        scene.frame_set(f)
        posed[bone] = list(arm.pose.bones[bone].rotation_quaternion)
    return {"keys": keys, "posed": posed}


def inventory():
    return {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in ("objects", "actions", "collections", "cameras", "armatures", "meshes", "images")}


# A second import of the same session into the same scene, fitted again with the analytic
# solver (another fit: other bone lengths, joints up to 1.6 mm from the first fit's): it updates
# the session's objects in place, under the animator's layers.
reimport = {"before": inventory(), "layers_before": layers(), "scene_camera": scene.camera.name}
reimport["import"] = list(bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "refit"), solver="ANALYTIC"))
reimport["after"] = inventory()
reimport["layers_after"] = layers()
reimport["scene_camera_after"] = scene.camera.name
reimport["wing_is_the_same_object"] = scene.objects.get("wing") == arm
reimport["nla"] = nla()
reimport["timeline_markers"] = timeline_markers()
reimport["heads"] = {f: heads_at(f) for f in frames}
reimport["bone_lengths"] = {b.name: b.length for b in arm.data.bones}
reimport["markers"] = sum(1 for o in scene.objects if o.type == "EMPTY" and "wingfit_provenance_runs" in o)
reimport["fit"] = scene["wingfit_fit"]
out["reimport"] = reimport
print("ADDON " + json.dumps(out))
