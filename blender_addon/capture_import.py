"""File > Import > Wing capture (session .toml): `wingfit run` in the background (a modal operator
polls it and shows its progress), then the fitted wing (wing.glb, through Blender's glTF
importer; or, as an option, the full bird of `wingfit export --bilateral mirror|fitted`), one camera per
calibrated camera with its own resolution, each camera's footage, the capture's frame range and
rate, the measured markers with their provenance, and on each arm bone whether the markers placed
it (joints.csv's status columns). Importing a session the scene already
holds updates its objects in place: the new fit's take replaces the base action under the
animator's own NLA layers, which stay as they are."""

import csv
import json
import pathlib
import re
import tempfile

import bpy
from bpy_extras import anim_utils
from bpy_extras.io_utils import ImportHelper
from mathutils import Matrix, Vector

from . import preferences, runner

# Object colours (Workbench's "Object" colour type), as `wingfit overlay` draws the same parts.
OBJECT_COLOURS = {
    "wing bones": (1.0, 1.0, 1.0, 1.0),
    "wing feathers": (1.0, 0.82, 0.24, 1.0),
    "wing surface": (0.24, 0.67, 1.0, 1.0),
    "marker mesh": (0.9, 0.31, 0.9, 1.0),
    # A full bird's body and tail fan, which `wingfit overlay` does not draw: a muted brown, to
    # stand apart from the fitted parts.
    "bird body": (0.55, 0.42, 0.32, 1.0),
}
MOVIE_EXTENSIONS = {".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm"}
# The sphere every marker dot shares: how a marker's dot is told from an object of the animator's
# parented to it.
DOT_MESH = "wingfit marker dot"
# The import's NLA tracks on the armature: the take, and a muted one with each wingbeat. Any other
# track is the animator's, and a re-import leaves it alone.
TAKE_TRACK = "wingfit take"
CYCLES_TRACK = "wingfit cycles"
# Slotted actions keep their F-curves per slot (Blender 4.4 and later); bpy_extras's helper for
# reading them is there from the same versions on, and before it an action's are `Action.fcurves`.
SLOTTED_ACTIONS = hasattr(anim_utils, "action_get_channelbag_for_slot")


def fit_dir_for(session_path):
    p = pathlib.Path(session_path)
    return p.with_name(p.stem + "_fit")


def run_args(session, fit_dir, solver, rig):
    args = ["run", session, "--out", fit_dir]
    if solver != "SESSION":
        args += ["--solver", solver.lower()]
    if rig:
        args += ["--rig", bpy.path.abspath(rig)]
    return args


def set_frame_rate(scene, fps):
    """One scene frame per capture frame: Blender's rate is an integer over a base."""
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps


# Playback presets: the rate the take plays at, one scene frame per capture frame (0: the capture's).
PLAYBACK_RATES = {"REAL": 0.0, "SLOW24": 24.0, "SLOW25": 25.0, "SLOW30": 30.0}


def time_note(capture_fps, rate=0.0):
    note = f"scene frame f is capture frame f, at f / {capture_fps:g} s"
    if rate:
        note += f"; played at {rate:g} fps, {capture_fps / rate:.3g} times slower than life"
    return note


def set_playback(scene, rate):
    """Plays the take at `rate` frames a second (0: in real time): slow motion by capture fps /
    rate, each captured frame shown once. Only the scene's rate changes: keys, markers, footage
    and frame numbers stay, so frame f is still capture frame f."""
    fps = scene["wingfit_capture_fps"]
    set_frame_rate(scene, rate or fps)
    scene["wingfit_time"] = time_note(fps, rate)
    scene["wingfit_playback_fps"] = rate or fps


def apply_camera_resolution(scene, force=False):
    """Each wingfit camera keeps its own image size, applied when it becomes the scene's camera
    (or when `force`). Only then: a size or a resolution percentage the user sets afterwards is
    theirs to keep (a preview at 25% stays at 25%)."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or "wingfit_resolution" not in cam.data:
        return
    w, h = cam.data["wingfit_resolution"]
    ax, ay = cam.data["wingfit_pixel_aspect"]
    applied = json.dumps([cam.name, w, h])
    if not force and scene.get("wingfit_applied_camera") == applied:
        return
    scene["wingfit_applied_camera"] = applied
    r = scene.render
    if (r.resolution_x, r.resolution_y) != (w, h) or (r.pixel_aspect_x, r.pixel_aspect_y) != (ax, ay):
        r.resolution_x, r.resolution_y = w, h
        r.pixel_aspect_x, r.pixel_aspect_y = ax, ay


@bpy.app.handlers.persistent
def _on_update(scene, _depsgraph=None):
    apply_camera_resolution(scene)


def first_footage_frame(footage, offset):
    """The file showing capture frame 0, and the number Blender reads from its name."""
    p = pathlib.Path(footage)
    if "%" in p.name:
        first = p.with_name(p.name % offset)
    elif p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in {".png", ".jpg", ".jpeg", ".exr"} | MOVIE_EXTENSIONS)
        if not files:
            raise runner.WingfitError(f"{p}: the footage folder has no images")
        first = files[0] if files[0].suffix.lower() in MOVIE_EXTENSIONS else files[min(max(offset, 0), len(files) - 1)]
    else:
        first = p
    if not first.is_file():
        raise runner.WingfitError(f"{first}: no such footage file (capture frame 0 of {footage}, offset {offset})")
    digits = re.findall(r"\d+", first.stem)
    return first, int(digits[-1]) if digits else 0


def load_footage(spec, n_frames):
    """The footage as a Blender image (a sequence or a movie), and the image-user offset that
    shows capture frame f at scene frame f: Blender shows image number f - start + 1 + offset."""
    first, number = first_footage_frame(spec["footage"], spec.get("footage_offset", 0))
    img = bpy.data.images.load(str(first), check_existing=True)
    if first.suffix.lower() in MOVIE_EXTENSIONS:
        img.source = "MOVIE"
        offset = spec.get("footage_offset", 0)
    else:
        img.source = "SEQUENCE"
        offset = number - 1
    img.colorspace_settings.name = "sRGB"
    img["wingfit_frame_offset"] = offset
    img["wingfit_frames"] = n_frames
    return img


def place_camera(spec, collection):
    """The session camera `spec` as a camera object in `collection`: the one an earlier import of
    the session made, brought up to date, else a new one."""
    obj = next((o for o in collection.objects if o.type == "CAMERA" and o.data.get("wingfit_camera") == spec["name"]), None)
    if obj is None:
        obj = bpy.data.objects.new(f"camera {spec['name']}", bpy.data.cameras.new(spec["name"]))
        collection.objects.link(obj)
    b = spec["blender"]
    data = obj.data
    data.sensor_fit = b["sensor_fit"]
    data.sensor_width = b["sensor_width_mm"]
    data.lens = b["lens_mm"]
    data.shift_x, data.shift_y = b["shift_x"], b["shift_y"]
    data.clip_start, data.clip_end = 0.01, 1000.0
    data["wingfit_camera"] = spec["name"]
    data["wingfit_resolution"] = b["resolution"]
    data["wingfit_pixel_aspect"] = b["pixel_aspect"]
    data["wingfit_pinhole_max_px"] = spec["pinhole_max_px"]
    obj.matrix_world = Matrix.Translation(Vector(b["location"])) @ Matrix(b["rotation"]).to_4x4()
    return obj


def provenance_runs(markers_csv):
    """{landmark: [[first, last, provenance], ...]} for every present sample of markers.csv."""
    with open(markers_csv, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for k, h in enumerate(header):
        if not h.endswith("_provenance"):
            continue
        runs = []
        for r in body:
            f, p = int(r[0]), r[k]
            if p == "missing":
                continue
            if runs and runs[-1][2] == p and runs[-1][1] + 1 == f:
                runs[-1][1] = f
            else:
                runs.append([f, f, p])
        out[h[: -len("_provenance")]] = runs
    return out


# joints.csv's joints, and the bones between them: a bone's head and tail.
BONE_JOINTS = {"humerus": ("shoulder", "elbow"), "forearm": ("elbow", "wrist"), "manus": ("wrist", "manus_tip")}
# `wingfit_status` on a pose bone: how much of the bone's pose is estimated.
STATUS_CODES = {"fitted": 0, "carried": 1, "unfitted": 2}


def bone_status_runs(joints_csv):
    """{bone: [[first, last, status], ...]} over every frame of joints.csv, a bone's status being
    the less measured of its head's and its tail's; {} for a fit written before joints.csv had
    status columns."""
    with open(joints_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "shoulder_status" not in rows[0]:
        return {}
    out = {}
    for bone, ends in BONE_JOINTS.items():
        runs = []
        for r in rows:
            f = int(r["frame"])
            s = max((r[f"{j}_status"] for j in ends), key=STATUS_CODES.__getitem__)
            if runs and runs[-1][2] == s and runs[-1][1] + 1 == f:
                runs[-1][1] = f
            else:
                runs.append([f, f, s])
        out[bone] = runs
    return out


def rig_bones(arm):
    """{rig name: armature bone name} of the fitted bones: the exporter names bones with the
    wing's side (`humerus.R`, `p1.L`) and keeps the rig's own name in each node's extras (`bone`),
    which the glTF importer keeps as a custom property on the bone. A full bird's other wing has
    the same rig names; its bones say `other_wing` (fitted to its own markers or mirrored) and the
    tail `estimated`, and they are left out, so that a rig name finds the fitted wing's bone, whose
    status is joints.csv's."""
    return {b.get("bone", b.name): b.name for b in arm.data.bones if "estimated" not in b and not b.get("other_wing")}


def mark_estimated(arm):
    """`wingfit_estimated` on each pose bone the fit did not place (a full bird's mirrored wing,
    "mirrored", and its tail, "drawn"), beside the status of the fitted ones."""
    for b in arm.data.bones:
        if "estimated" in b:
            arm.pose.bones[b.name]["wingfit_estimated"] = b["estimated"]


def mark_bone_status(arm, runs):
    """Each bone's runs as a JSON custom property on its pose bone, and `wingfit_status` keyed
    (constant) over the take: 0 where the markers placed both its ends, 1 where one was carried
    across a gap, 2 where one was not placed (the glb has no key for such a frame, which plays
    interpolated, and an unplaced manus tip is held on the forearm)."""
    arm["wingfit_status_codes"] = json.dumps(STATUS_CODES)
    names = rig_bones(arm)
    for bone, bone_runs in runs.items():
        pb = arm.pose.bones.get(names.get(bone, bone))
        if pb is None:
            continue
        pb["wingfit_status_runs"] = json.dumps(bone_runs)
        for first, _last, s in bone_runs:
            pb["wingfit_status"] = STATUS_CODES[s]
            pb.keyframe_insert('["wingfit_status"]', frame=first)
    for fc in fcurves_of(arm):
        if fc.data_path.endswith('["wingfit_status"]'):
            for k in fc.keyframe_points:
                k.interpolation = "CONSTANT"
    arm.update_tag()


def true_lengths(context, arm):
    """Each bone as long as its limb or feather: glTF has no bone tails, so the importer guesses
    them; the exporter writes each joint's length in its node's extras (`length_m`, metres), which
    the importer keeps on the bone. A bone's head and axes stay, so the animation is unchanged."""
    lengths = {b.name: b["length_m"] for b in arm.data.bones if "length_m" in b}
    if not lengths:
        return
    # The body bone has no length of its own: drawn as long as the humerus, it no longer dwarfs
    # the wing (the importer made the old root 415 mm).
    humerus = lengths.get(rig_bones(arm).get("humerus"), 0.0)
    for b in arm.data.bones:
        lengths.setdefault(b.name, humerus)
    active = context.view_layer.objects.active
    context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for name, length in lengths.items():
        if length > 0:
            arm.data.edit_bones[name].length = length
    bpy.ops.object.mode_set(mode="OBJECT")
    context.view_layer.objects.active = active


def bone_collections(arm, rig_feathers):
    """The armature's bone collections: `body` (the body bone, and a full bird's tail), `arm`
    (humerus, forearm, manus), `primaries` and `secondaries` (the rig's feathers on the manus and
    on the forearm). A full bird's two wings share them, as one tract is shown or hidden on both
    sides; the side is in each bone's name, for Blender's mirror tools."""
    groups = {"body": ["body", "tail"], "arm": ["humerus", "forearm", "manus"], "primaries": [], "secondaries": []}
    for name, bone in rig_feathers:
        groups["primaries" if bone == "manus" else "secondaries"].append(name)
    group_of = {n: group for group, members in groups.items() for n in members}
    for group in groups:
        arm.data.collections.get(group) or arm.data.collections.new(group)
    for b in arm.data.bones:
        group = group_of.get(b.get("bone", b.name))
        if group is not None:
            arm.data.collections[group].assign(b)


def rig_feathers(fit_dir):
    """(name, bone) of each feather of the fit's rig (rig.toml in the fit directory)."""
    import tomllib

    rig = tomllib.loads((pathlib.Path(fit_dir) / "rig.toml").read_text())
    return [(f["name"], f["bone"]) for f in rig.get("feathers", [])]


def take_name(session):
    """A take's name: its session file's stem, or its folder's name for a file called session.toml."""
    p = pathlib.Path(session)
    return p.parent.name if p.stem == "session" and p.parent.name else p.stem


def take_strip(obj):
    """The take's strip on an armature the import made, else None."""
    ad = obj.animation_data
    track = ad.nla_tracks.get(TAKE_TRACK) if ad else None
    return track.strips[0] if track and len(track.strips) else None


def wingbeat_nla(scene, arm, name, cycles, action, slot=None):
    """The take `action` (its `slot` from Blender 4.4) as an NLA strip named after the session,
    one strip per wingbeat cycle on a muted track below it (to solo, loop or copy), and timeline
    markers at each cycle's start, downstroke end and end. The armature's own action slot and its
    other tracks are the animator's layers: a re-import refills the two tracks where they are, so
    the layers above them still play over the new take."""
    ad = arm.animation_data_create()
    action.name = name
    first, last = (int(round(v)) for v in action.frame_range)
    cycle_track = ad.nla_tracks.get(CYCLES_TRACK)
    if cycle_track is None:
        cycle_track = ad.nla_tracks.new()
        cycle_track.name = CYCLES_TRACK
    take = ad.nla_tracks.get(TAKE_TRACK)
    if take is None:
        take = ad.nla_tracks.new(prev=cycle_track)
        take.name = TAKE_TRACK
    for track in (cycle_track, take):
        for strip in list(track.strips):
            track.strips.remove(strip)
    strips = [take.strips.new(name, first, action)]
    for c in cycles:
        strip = cycle_track.strips.new(f"{name} cycle {c['cycle']}", c["start_frame"], action)
        strip.action_frame_start, strip.action_frame_end = c["start_frame"], c["end_frame"]
        strips.append(strip)
    # A new strip picks its slot by the object's name, which the animator may have changed.
    if slot is not None:
        for strip in strips:
            strip.action_slot = slot
    cycle_track.mute = True
    for m in [m for m in scene.timeline_markers if m.name.startswith("wingfit ")]:
        scene.timeline_markers.remove(m)
    for c in cycles:
        k = c["cycle"]
        for label, frame in (("start", c["start_frame"]), ("downstroke end", c["bottom_frame"]), ("end", c["end_frame"])):
            scene.timeline_markers.new(f"wingfit cycle {k} {label}", frame=frame)


def action_fcurves(action, slot=None):
    """An action's F-curves for one slot. From Blender 4.4 an action keeps them per slot, in a
    channel bag (5.0 has no `Action.fcurves`); before, on the action itself."""
    if action is None:
        return []
    if SLOTTED_ACTIONS:
        bag = anim_utils.action_get_channelbag_for_slot(action, slot)
        return list(bag.fcurves) if bag else []
    return list(action.fcurves)


def fcurves_of(obj):
    """The F-curves of the object's active action."""
    ad = obj.animation_data
    if ad is None:
        return []
    return action_fcurves(ad.action, ad.action_slot if SLOTTED_ACTIONS else None)


def mark_provenance(obj, runs):
    """The runs as a JSON custom property, and `wingfit_filled` keyed (constant) over the take:
    1 where the sample was filled by the spline, 0 where it was measured (or smoothed)."""
    obj["wingfit_provenance_runs"] = json.dumps(runs)
    for first, _last, p in runs:
        obj["wingfit_filled"] = int(p == "filled")
        obj.keyframe_insert('["wingfit_filled"]', frame=first)
    for fc in fcurves_of(obj):
        if fc.data_path == '["wingfit_filled"]':
            for k in fc.keyframe_points:
                k.interpolation = "CONSTANT"
    # The evaluated copy predates the new property: without this it never sees it.
    obj.update_tag()


def marker_dots(markers, collection, radius=0.0015):
    """A small sphere on each marker empty that has none yet, so that renders show where the
    markers are."""
    mesh = bpy.data.meshes.get(DOT_MESH)
    if mesh is None:
        import bmesh

        mesh = bpy.data.meshes.new(DOT_MESH)
        bm = bmesh.new()
        bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=radius)
        bm.to_mesh(mesh)
        bm.free()
    for m in markers:
        if any(c.data == mesh for c in m.children):
            continue
        dot = bpy.data.objects.new(f"dot {m.name}", mesh)
        dot.parent = m
        dot.color = (0.2, 0.9, 0.35, 1.0)
        collection.objects.link(dot)


def base_name(name):
    """A name without the ".001" Blender gives a second ID of the same name."""
    return re.sub(r"\.\d{3}$", "", name)


def session_collection(scene, session):
    """The collection an earlier import of `session` made in the scene, or None."""
    wanted = pathlib.Path(session).resolve()
    for c in scene.collection.children_recursive:
        if "wingfit_session" in c and pathlib.Path(c["wingfit_session"]).resolve() == wanted:
            return c
    return None


def claim_slot(slot, obj):
    """The slot, named after `obj`: the importer named it after the object it made (`OBwing.001`
    on a re-import), which Blender's slot matching and its slot menus go by."""
    if slot is not None and slot.name_display != obj.name:
        slot.name_display = obj.name
    return slot


def adopt(keeper, new, replaced):
    """Moves one re-imported object's transform, custom properties, data and animation onto its
    counterpart from the earlier import, and adds what the counterpart no longer uses to
    `replaced` as (old, new)."""
    keeper.matrix_parent_inverse = new.matrix_parent_inverse.copy()
    keeper.matrix_basis = new.matrix_basis.copy()
    for k in new.keys():
        keeper[k] = new[k]
    if new.data is not None and keeper.data != new.data:
        replaced.append((keeper.data, new.data))
        keeper.data = new.data
    if new.type == "ARMATURE":
        # Pose bones belong to the object, not to its data: their status comes across by hand.
        for pb in new.pose.bones:
            target = keeper.pose.bones.get(pb.name)
            if target is not None:
                for k in pb.keys():
                    target[k] = pb[k]
    elif new.animation_data and new.animation_data.action:
        ad = keeper.animation_data_create()
        replaced.append((ad.action, new.animation_data.action))
        ad.action = new.animation_data.action
        if SLOTTED_ACTIONS:
            ad.action_slot = claim_slot(new.animation_data.action_slot, keeper)
    keeper.update_tag()


def update_in_place(root, imported, replaced):
    """A re-import of the session in `root`: each imported object's counterpart (the same glTF
    node) takes what it brings and the imported one is deleted, so that the session's objects
    keep their names and whatever refers to them (the animator's layers, modifiers, parents)
    stays. An object new in this fit stays, hung on the session's objects; one the fit no longer
    has goes, with its marker dot. Returns the session's objects, one for each imported."""
    old = {o["wingfit_node"]: o for o in root.all_objects if "wingfit_node" in o}
    keepers = {o: old.pop(o["wingfit_node"], o) for o in imported}
    for o, keeper in keepers.items():
        if keeper is not o:
            adopt(keeper, o, replaced)
            continue
        if o.parent in keepers:
            o.parent = keepers[o.parent]
        for m in o.modifiers:
            if getattr(m, "object", None) in keepers:
                m.object = keepers[m.object]
    for o in old.values():
        for gone in [*(c for c in o.children if c.data and c.data.name == DOT_MESH), o]:
            bpy.data.objects.remove(gone)
    for o, keeper in keepers.items():
        if keeper is not o:
            bpy.data.objects.remove(o)
    return list(keepers.values())


def retire(replaced):
    """Deletes each old datablock or action a re-import replaced, once nothing uses it, and gives
    its name to the new one (no ".001"). One the animator still uses (a strip of the old take on
    a track of their own) stays, under its name."""
    for old, new in dict.fromkeys(replaced):
        if old is None or old == new or old.users:
            continue
        name = old.name
        bpy.data.batch_remove([old])
        new.name = name


def full_bird_note(bird, side):
    """What of a full bird is estimated, from its glb's scene extras `full_bird`."""
    other = {"right": "left", "left": "right"}.get(side, "other")
    plane = (
        f"the body's sagittal plane (midline {bird['midline_left_m'] * 1000:.1f} mm left of body.csv's "
        f"reference, from the {bird['midline_from']})"
    )
    if bird.get("other_wing") == "fitted":
        frames = sum(b - a + 1 for a, b in bird.get("mirrored_frames", []))
        gaps = f"; in {frames} frames its fit lacks it is the {side} wing mirrored in {plane}" if frames else ""
        return f"the {other} wing is fitted to its own markers{gaps}; the body and tail are drawn, not measured"
    return f"the {other} wing is the fitted {side} wing mirrored in {plane}; the body and tail are drawn; none of them is measured"


def build_scene(context, session, fit_dir, cameras, report, glb=None):
    """Everything but the fit itself, which `wingfit run` made in `fit_dir` (`report` is its
    report.json, read), from its wing.glb or from `glb` (a full bird exported from it). A session
    the scene already holds is updated in place (update_in_place); returns what the import made,
    and whether it was such an update."""
    fit_dir = pathlib.Path(fit_dir)
    scene = context.scene
    fps = report["fps"]
    with open(fit_dir / "joints.csv") as f:
        n_frames = sum(1 for _ in f) - 1
    set_frame_rate(scene, fps)
    scene.frame_start, scene.frame_end = 0, n_frames - 1
    scene["wingfit_session"] = str(session)
    scene["wingfit_fit"] = str(fit_dir)
    scene["wingfit_capture_fps"] = fps
    scene["wingfit_time"] = time_note(fps)
    root = session_collection(scene, session)
    again = root is not None
    if root is None:
        root = bpy.data.collections.new(f"wingfit {pathlib.Path(session).stem}")
        root["wingfit_session"] = str(session)
        scene.collection.children.link(root)
    # The glb comes in outside the session's collection, to be told from what an earlier import
    # of the session left there: in the scene's own collection, where 4.2's importer puts it
    # whichever collection is active.
    context.view_layer.active_layer_collection = context.view_layer.layer_collection
    before = set(bpy.data.objects)
    # The importer keeps the glb's scene extras on the scene: an earlier full bird's would
    # outlive a re-import of the wing alone.
    scene.pop("full_bird", None)
    # The importer places time t at frame t x the scene's rate, which was just set. No icosphere
    # bone shapes (and no `glTF_not_exported` collection for them): the bones are drawn as bones,
    # at the lengths the exporter wrote.
    bpy.ops.import_scene.gltf(filepath=str(glb or fit_dir / "wing.glb"), disable_bone_shape=True)
    imported = [o for o in bpy.data.objects if o not in before]
    # wing.glb says `"full_bird": null`.
    if scene.get("full_bird"):
        scene["wingfit_full_bird"] = full_bird_note(scene["full_bird"], scene.get("side", ""))
    else:
        scene.pop("wingfit_full_bird", None)
    # The glTF cameras have no principal point; the exact ones come from `wingfit cameras`.
    for o in [o for o in imported if o.type == "CAMERA"]:
        imported.remove(o)
        data = o.data
        bpy.data.objects.remove(o)
        if data.users == 0:
            bpy.data.cameras.remove(data)
    scene.frame_start, scene.frame_end = 0, n_frames - 1
    for o in imported:
        # The glTF node's name, which a second import of the same name would suffix.
        base = base_name(o.name)
        o["wingfit_node"] = base
        if base in OBJECT_COLOURS:
            o.color = OBJECT_COLOURS[base]
        # The study's mesh and the wing's surface are for checking and for shading; the overlay
        # shows the bones, feathers and markers.
        if base in ("marker mesh", "wing surface"):
            o.hide_render = True
        ad = o.animation_data
        if ad is not None:
            # The importer also keeps each action on a muted NLA track of its own.
            for track in [t for t in ad.nla_tracks if any(s.action == ad.action for s in t.strips)]:
                ad.nla_tracks.remove(track)
    arm = next(o for o in imported if o.type == "ARMATURE")
    true_lengths(context, arm)
    bone_collections(arm, rig_feathers(fit_dir))
    mark_estimated(arm)
    mark_bone_status(arm, bone_status_runs(fit_dir / "joints.csv"))
    take, slot = arm.animation_data.action, arm.animation_data.action_slot if SLOTTED_ACTIONS else None
    arm.animation_data.action = None
    runs = provenance_runs(fit_dir / "markers.csv")
    for o in imported:
        # The glTF importer keeps node extras as custom properties: marker empties say their landmark.
        if o.type == "EMPTY" and o.get("landmark") in runs:
            mark_provenance(o, runs[o["landmark"]])
    replaced = []
    objects = update_in_place(root, imported, replaced) if again else imported
    for o in objects:
        if root not in o.users_collection:
            for c in o.users_collection:
                c.objects.unlink(o)
            root.objects.link(o)
    arm = next(o for o in objects if o.type == "ARMATURE")
    previous = take_strip(arm)
    if previous is not None:
        replaced.append((previous.action, take))
    wingbeat_nla(scene, arm, take_name(session), report.get("wingbeats", {}).get("cycles", []), take, claim_slot(slot, arm))
    retire(replaced)
    markers = [o for o in objects if o.type == "EMPTY" and o.get("landmark") in runs]
    dots = next((c for c in root.children if base_name(c.name) == "wingfit marker dots"), None)
    if dots is None:
        dots = bpy.data.collections.new("wingfit marker dots")
        root.children.link(dots)
    marker_dots(markers, dots)
    wanted = {spec["name"] for spec in cameras}
    for o in [o for o in root.objects if o.type == "CAMERA" and o.data.get("wingfit_camera") not in wanted]:
        bpy.data.objects.remove(o)
    cams = []
    for spec in cameras:
        cam = place_camera(spec, root)
        if spec.get("footage"):
            img = load_footage(spec, n_frames)
            backgrounds = cam.data.background_images
            bg = next((b for b in backgrounds if b.image and b.image.name == cam.data.get("wingfit_footage")), None) or backgrounds.new()
            cam.data["wingfit_footage"] = img.name
            cam.data.show_background_images = True
            bg.image = img
            bg.image_user.frame_start = 0
            bg.image_user.frame_offset = img["wingfit_frame_offset"]
            bg.image_user.frame_duration = n_frames
            bg.image_user.use_auto_refresh = True
        cams.append(cam)
    # A re-import keeps the camera the animator looks through.
    if cams and scene.camera not in cams:
        scene.camera = cams[0]
        apply_camera_resolution(scene)
    return {"markers": len(markers), "cameras": len(cams), "frames": n_frames, "updated": again, "bones": len(arm.data.bones)}


class WINGFIT_OT_import_session(bpy.types.Operator, ImportHelper):
    """Fit a wing capture with wingfit and bring in the rig, cameras, footage and markers (a session already in the scene is updated in place, under your own NLA layers)"""

    bl_idname = "import_scene.wingfit_session"
    bl_label = "Import Wing Capture"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".toml"
    filter_glob: bpy.props.StringProperty(default="*.toml", options={"HIDDEN"})
    fit_dir: bpy.props.StringProperty(
        name="Fit folder",
        description="Where `wingfit run` writes the fit; empty: SESSION_fit beside the session",
        subtype="DIR_PATH",
        default="",
    )
    solver: bpy.props.EnumProperty(
        name="Solver",
        items=[("SESSION", "As the session says", ""), ("LSQ", "Least squares", ""), ("ANALYTIC", "Analytic IK", "")],
        default="SESSION",
    )
    full_bird: bpy.props.BoolProperty(
        name="Full bird (the other wing, body and tail)",
        description="Also the other wing, with the rig's body and tail: fitted to its own markers when the session's [wings] maps both wings "
        "(`wingfit export --bilateral fitted`), else the fitted one mirrored in the body's sagittal plane (`--bilateral mirror`); "
        "what is estimated, not measured, is flagged so on its bones",
        default=False,
    )

    _timer = None
    _job = None

    def _start(self, context):
        session = bpy.path.abspath(self.filepath)
        self._session = session
        self._fit = bpy.path.abspath(self.fit_dir) if self.fit_dir else str(fit_dir_for(session))
        self._binary = preferences.binary(context)
        return runner.Job(self._binary, *run_args(session, self._fit, self.solver, preferences.prefs(context).default_rig))

    def _finish(self, context):
        self._job.result()
        # The fit is read only once its manifest vouches for it: one whole run, not a folder an
        # interrupted or concurrent run left mixed.
        runner.run(self._binary, "check", self._fit)
        # `wingfit run` writes cameras.json, what `wingfit cameras --json` prints for the session,
        # when the session has [[camera]] tables: the same cameras, without reading it all again.
        cams = pathlib.Path(self._fit) / "cameras.json"
        cameras = json.loads(cams.read_text()) if cams.is_file() else []
        # The full bird is written outside the fit folder: `wingfit run` refuses to replace a
        # folder holding a file its manifest does not list, so a bird.glb there would stop the
        # next import of the session.
        report = json.loads((pathlib.Path(self._fit) / "report.json").read_text())
        with tempfile.TemporaryDirectory(prefix="wingfit_bird_") as tmp:
            bird = None
            if self.full_bird:
                bird = pathlib.Path(tmp) / "bird.glb"
                how = "fitted" if report.get("other_wing") else "mirror"
                runner.run(self._binary, "export", self._fit, "--bilateral", how, "--out", bird)
            made = build_scene(context, self._session, self._fit, cameras, report, bird)
        done = "updated the session in place: " if made["updated"] else ""
        self.report({"INFO"}, f"wingfit: {done}{made['frames']} frames, {made['bones']} bones, {made['cameras']} cameras, {made['markers']} markers from {self._fit}")
        other = report.get("other_wing")
        if other and not self.full_bird:
            self.report({"INFO"}, f"wingfit: the session fitted the {other['side']} wing too (in {other['folder']}); import with \"Full bird\" to bring it in")

    def execute(self, context):
        try:
            self._job = self._start(context)
            if bpy.app.background or context.window is None:
                self._job.wait()
                self._finish(context)
                return {"FINISHED"}
        except runner.WingfitError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
            self._end(context)
            self.report({"WARNING"}, "wingfit: cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.window_manager.progress_update(self._job.fraction())
        context.workspace.status_text_set(self._job.status() + "  (Esc to cancel)")
        if self._job.poll() is None:
            return {"RUNNING_MODAL"}
        self._end(context)
        try:
            self._finish(context)
        except runner.WingfitError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        context.workspace.status_text_set(None)


class WINGFIT_OT_playback(bpy.types.Operator):
    """Play the imported take in real time or in slow motion (each captured frame shown once at the chosen rate)"""

    bl_idname = "scene.wingfit_playback"
    bl_label = "Wing Take Playback"
    bl_options = {"REGISTER", "UNDO"}

    speed: bpy.props.EnumProperty(
        name="Speed",
        items=[
            ("REAL", "Real time", "The capture's own rate"),
            ("SLOW24", "Slow motion at 24 fps", "One captured frame per frame at 24 fps"),
            ("SLOW25", "Slow motion at 25 fps", "One captured frame per frame at 25 fps"),
            ("SLOW30", "Slow motion at 30 fps", "One captured frame per frame at 30 fps"),
        ],
        default="SLOW24",
    )

    @classmethod
    def poll(cls, context):
        return "wingfit_capture_fps" in context.scene

    def execute(self, context):
        set_playback(context.scene, PLAYBACK_RATES[self.speed])
        self.report({"INFO"}, "wingfit: " + context.scene["wingfit_time"])
        return {"FINISHED"}


def draw_playback(self, context):
    if "wingfit_capture_fps" in context.scene:
        self.layout.operator_menu_enum(WINGFIT_OT_playback.bl_idname, "speed", text="Wing take speed")


def menu_import(self, context):
    self.layout.operator(WINGFIT_OT_import_session.bl_idname, text="Wing capture (session .toml)")


def register():
    bpy.utils.register_class(WINGFIT_OT_import_session)
    bpy.utils.register_class(WINGFIT_OT_playback)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    bpy.types.TIME_PT_playback.append(draw_playback)
    bpy.app.handlers.depsgraph_update_post.append(_on_update)
    bpy.app.handlers.frame_change_pre.append(_on_update)


def unregister():
    for handlers in (bpy.app.handlers.depsgraph_update_post, bpy.app.handlers.frame_change_pre):
        if _on_update in handlers:
            handlers.remove(_on_update)
    bpy.types.TIME_PT_playback.remove(draw_playback)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    bpy.utils.unregister_class(WINGFIT_OT_playback)
    bpy.utils.unregister_class(WINGFIT_OT_import_session)
