"""Object > Animation > Retarget Wing Take: the imported wing's motion onto an armature of the
user's own. This module owns the bone map (wingfit bone -> the user's bone: matched by name, kept
on the target armature as JSON in its `wingfit_retarget_map` custom property, saved to and loaded
from a preset file) and the bake: a new action on the target, named after the take, keyed on
every frame of the take or of one wingbeat, in which each mapped bone points where its wingfit
bone points while keeping its own rest roll, length and hierarchy. It reads the poses Blender
plays from the imported take; it fits nothing."""

import json
import pathlib
import re

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper
from mathutils import Matrix, Vector

# The import's NLA track holding the take: how the wingfit armature is told from the user's.
from .capture_import import TAKE_TRACK, take_strip

MAP_PROPERTY = "wingfit_retarget_map"
PRESET_FORMAT = "wingfit retarget map"
PRESET_VERSION = 1


class RetargetError(Exception):
    """A mistake in the map or the scene, to show the user as it is."""


# The names each wingfit bone goes by, best first: a rig with both `body` and `root` bones has
# its body on `body` (a root is often a control bone at the origin).
SYNONYMS = {
    "body": ("body", "torso", "thorax", "trunk", "chest", "root"),
    "humerus": ("humerus", "upperarm", "arm", "brachium"),
    "forearm": ("forearm", "lowerarm", "ulna", "antebrachium", "radius"),
    "manus": ("manus", "hand", "carpometacarpus", "cmc"),
}
ALIASES = {name: (kind, rank) for kind, names in SYNONYMS.items() for rank, name in enumerate(names)}
# Feathers by their number: p1, P_01, primary_1, prim1, Primary01, remex_p3 ...; s1, sec_2, secondary03.
FEATHER = re.compile(r"^(?:remex)?(?P<kind>p|prim|primary|primaries|s|sec|secondary|secondaries)0*(?P<n>\d+)$")
SIDE_SUFFIX = re.compile(r"^(?P<core>.+?)(?:[._\- ](?P<s>[lr])|[._\- ]?(?P<w>left|right))$", re.IGNORECASE)
SIDE_PREFIX = re.compile(r"^(?:(?P<s>[lr])[._\- ]|(?P<w>left|right)[._\- ]?)(?P<core>.+)$", re.IGNORECASE)


def canonical(name):
    """(wingfit bone kind, side "L"/"R"/None, synonym rank) for a bone name, or None when the name
    is none of the wing's: `UpperArm.R` is ("humerus", "R", 1), `mixamorig:LeftHand` ("manus",
    "L", 1), `Primary_01.R` ("p1", "R", 0), wingfit's own `p1.R` and `root` ("p1", "R", 0) and
    ("body", None, 5)."""
    core = name.rsplit(":", 1)[-1]
    side = None
    for pattern in (SIDE_SUFFIX, SIDE_PREFIX):
        m = pattern.match(core)
        if m:
            side = (m["s"] or m["w"][0]).upper()
            core = m["core"]
            break
    core = re.sub(r"[._\- ]", "", core.lower())
    if core in ALIASES:
        kind, rank = ALIASES[core]
        return kind, side, rank
    m = FEATHER.match(core)
    if m and int(m["n"]) > 0:
        return f"{m['kind'][0]}{int(m['n'])}", side, 0
    return None


def auto_match(source_names, target_names, default_side=None):
    """{wingfit bone: target bone} by name. A wingfit bone without a side is the fit's side
    (`default_side`); it goes to the target bone of the same kind on that side, else to one with
    no side, never to the other wing (its motion would be the mirror image)."""
    candidates = {}
    for index, name in enumerate(target_names):
        c = canonical(name)
        if c:
            kind, side, rank = c
            candidates.setdefault((kind, side), []).append((rank, index, name))
    used, out = set(), {}
    for s in source_names:
        c = canonical(s)
        if not c:
            continue
        kind, side, _ = c
        side = side or default_side
        keys = [(kind, side), (kind, None)] if side else [(kind, None)]
        for key in keys:
            free = sorted(t for t in candidates.get(key, []) if t[2] not in used)
            if free:
                out[s] = free[0][2]
                used.add(free[0][2])
                break
    return out


def fit_side(context):
    """"R" or "L", the wing the fit is of (report.json's side), or None when the scene says no fit."""
    fit = context.scene.get("wingfit_fit")
    try:
        side = json.loads((pathlib.Path(fit) / "report.json").read_text()).get("side", "")
    except (TypeError, OSError, ValueError):
        return None
    return {"right": "R", "left": "L"}.get(side)


def wingfit_armatures(scene):
    return [o for o in scene.objects if o.type == "ARMATURE" and take_strip(o) is not None]


def find_source(context, name=""):
    if name:
        obj = context.scene.objects.get(name)
        if obj is None or obj.type != "ARMATURE" or take_strip(obj) is None:
            raise RetargetError(f"{name} is not an armature imported by wingfit (it has no '{TAKE_TRACK}' NLA track)")
        return obj
    found = wingfit_armatures(context.scene)
    if not found:
        raise RetargetError("the scene has no wing imported by wingfit (File > Import > Wing capture)")
    return found[0]


def read_map(target):
    if MAP_PROPERTY not in target:
        return None
    try:
        m = json.loads(target[MAP_PROPERTY])
    except (TypeError, ValueError) as e:
        raise RetargetError(f"{target.name}'s {MAP_PROPERTY} custom property is not JSON: {e}") from e
    return check_map(m, f"{target.name}'s {MAP_PROPERTY}")


def check_map(m, where):
    if not isinstance(m, dict) or not all(isinstance(k, str) and isinstance(v, (str, type(None))) for k, v in m.items()):
        raise RetargetError(f"{where}: the map is an object of wingfit bone names to bone names")
    return m


def write_map(target, mapping):
    target[MAP_PROPERTY] = json.dumps(mapping, indent=1)


def resolve(mapping, source, target, default_side=None):
    """[(wingfit bone, target bone)] for the map's entries with a target (an empty one unmaps its
    bone). A preset's wingfit bone is found by its name, else by what the name means (a map
    written for `humerus` applies to a fit whose bone is `humerus.R`). Raises naming the first
    bone an armature lacks, or a target bone given two wingfit bones."""
    by_kind = {}
    for b in source.data.bones:
        c = canonical(b.name)
        if c:
            by_kind.setdefault((c[0], c[1] or default_side), b.name)
    pairs, taken = [], {}
    for s, t in mapping.items():
        if not t:
            continue
        if s not in source.data.bones:
            c = canonical(s)
            found = c and by_kind.get((c[0], c[1] or default_side))
            if not found:
                raise RetargetError(f"the retarget map names wingfit bone '{s}', which {source.name} does not have")
            s = found
        if t not in target.data.bones:
            raise RetargetError(f"the retarget map names bone '{t}' (for wingfit's {s}), which {target.name} does not have")
        if t in taken:
            raise RetargetError(f"the retarget map gives bone '{t}' of {target.name} two wingfit bones, {taken[t]} and {s}")
        taken[t] = s
        pairs.append((s, t))
    if not pairs:
        raise RetargetError(f"the retarget map maps no bone of {target.name}")
    return pairs


def bake_frames(context, source, span, cycle):
    """The frames to key: the take's strip, or the cycle's start to end frame (report.json)."""
    if span == "TAKE":
        strip = take_strip(source)
        return list(range(int(round(strip.frame_start)), int(round(strip.frame_end)) + 1))
    fit = context.scene.get("wingfit_fit")
    try:
        cycles = json.loads((pathlib.Path(fit) / "report.json").read_text())["wingbeats"]["cycles"]
    except (TypeError, OSError, ValueError, KeyError) as e:
        raise RetargetError(f"the fit's wingbeat cycles could not be read from {fit}/report.json: {e}") from e
    c = next((c for c in cycles if c["cycle"] == cycle), None)
    if c is None:
        raise RetargetError(f"the fit has {len(cycles)} full wingbeat cycles, so there is no cycle {cycle}")
    return list(range(c["start_frame"], c["end_frame"] + 1))


def rotation(m):
    return m.to_3x3().normalized().to_quaternion()


Y = Vector((0.0, 1.0, 0.0))


def pose_bases(context, source, target, pairs, frames, travel):
    """{target bone: [basis matrix per frame]} for the mapped bones and their ancestors.

    A mapped bone's world rotation is its wingfit bone's times a fixed turn about its own axis:
    the roll between the two bones at rest, once the wingfit bone's rest direction is swung
    (by the shortest turn) onto the target's. So the bone points where the wingfit bone points on
    every frame, whatever the target's rest pose, and keeps its rest roll relative to the wingfit
    bone's dorsal (+Z) axis. Heads stay where the target's own hierarchy and lengths put them;
    with `travel`, the bone mapped from wingfit's root (the body bone) moves as it does from the first frame.
    Ancestors that are not mapped are held at rest, so the action alone decides the pose."""
    scene = context.scene
    tmw = target.matrix_world
    t_rot = rotation(tmw)
    to_target = tmw.inverted()
    src_for = {t: s for s, t in pairs}
    offset = {}
    for s, t in pairs:
        rs0 = rotation(source.matrix_world @ source.data.bones[s].matrix_local)
        rt0 = rotation(tmw @ target.data.bones[t].matrix_local)
        swing = (rs0 @ Y).rotation_difference(rt0 @ Y)
        offset[t] = (swing @ rs0).inverted() @ rt0
    needed = set(src_for)
    for t in src_for:
        needed.update(p.name for p in target.data.bones[t].parent_recursive)
    order = sorted(needed, key=lambda n: len(target.data.bones[n].parent_recursive))
    travellers = {t for s, t in pairs if source.data.bones[s].parent is None} if travel else set()

    # The wingfit pose of every frame first: the target is not evaluated while it is keyed.
    played = []
    for f in frames:
        scene.frame_set(f)
        played.append({s: source.matrix_world @ source.pose.bones[s].matrix for s, _ in pairs})
    start_head = {t: tmw @ target.data.bones[t].head_local for t in travellers}
    bases = {n: [] for n in order}
    for pose in played:
        mats = {}
        for n in order:
            bone = target.data.bones[n]
            parent = bone.parent
            if parent is None:
                at_rest = bone.matrix_local.copy()
            else:
                at_rest = bone.convert_local_to_pose(Matrix.Identity(4), bone.matrix_local, parent_matrix=mats[parent.name], parent_matrix_local=parent.matrix_local)
            if n not in src_for:
                mats[n] = at_rest
                bases[n].append(Matrix.Identity(4))
                continue
            s = src_for[n]
            rot = t_rot.inverted() @ rotation(pose[s]) @ offset[n]
            head = at_rest.translation
            if n in travellers:
                moved = pose[s].translation - played[0][s].translation
                head = to_target @ (start_head[n] + moved)
            m = Matrix.LocRotScale(head, rot, at_rest.to_scale())
            mats[n] = m
            if parent is None:
                basis = bone.matrix_local.inverted() @ m
            else:
                basis = bone.convert_local_to_pose(m, bone.matrix_local, parent_matrix=mats[parent.name], parent_matrix_local=parent.matrix_local, invert=True)
            bases[n].append(basis)
    return bases


def key_bases(target, bases, frames, name):
    """A new action on the target (any action it had is kept, with a fake user), keyed with the
    bases in each bone's own rotation mode; continuous from frame to frame (no quaternion sign
    or Euler wrap flips between keys)."""
    ad = target.animation_data or target.animation_data_create()
    if ad.action is not None:
        ad.action.use_fake_user = True
    action = bpy.data.actions.new(name)
    ad.action = action
    for n, per_frame in bases.items():
        pb = target.pose.bones[n]
        previous = None
        for f, basis in zip(frames, per_frame):
            loc, quat, scale = basis.decompose()
            pb.location, pb.scale = loc, scale
            mode = pb.rotation_mode
            if mode == "QUATERNION":
                if previous is not None and quat.dot(previous) < 0:
                    quat.negate()
                pb.rotation_quaternion = previous = quat
                path = "rotation_quaternion"
            elif mode == "AXIS_ANGLE":
                axis, angle = quat.to_axis_angle()
                pb.rotation_axis_angle = (angle, *axis)
                path = "rotation_axis_angle"
            else:
                euler = quat.to_euler(mode, previous) if previous is not None else quat.to_euler(mode)
                pb.rotation_euler = previous = euler
                path = "rotation_euler"
            for p in ("location", path, "scale"):
                pb.keyframe_insert(p, frame=f, group=n)
    return action


def retarget(context, source, target, span="TAKE", cycle=1, travel=True):
    """Bakes the take (or one cycle) onto the target with its map (auto-matched and stored when
    it has none). Returns (action, pairs, frames)."""
    side = fit_side(context)
    mapping = read_map(target)
    if mapping is None:
        mapping = auto_match([b.name for b in source.data.bones], [b.name for b in target.data.bones], side)
        write_map(target, mapping)
    pairs = resolve(mapping, source, target, side)
    frames = bake_frames(context, source, span, cycle)
    take = take_strip(source).name
    name = f"{take} on {target.name}" if span == "TAKE" else f"{take} cycle {cycle} on {target.name}"
    current = context.scene.frame_current
    bases = pose_bases(context, source, target, pairs, frames, travel)
    action = key_bases(target, bases, frames, name)
    context.scene.frame_set(current)
    return action, pairs, frames


def _target(context):
    obj = context.active_object
    if obj is None or obj.type != "ARMATURE" or take_strip(obj) is not None:
        return None
    return obj


class _OnTarget:
    @classmethod
    def poll(cls, context):
        return _target(context) is not None and bool(wingfit_armatures(context.scene))


class WINGFIT_OT_retarget_match(_OnTarget, bpy.types.Operator):
    """Match the active armature's bones to wingfit's by name, replacing its retarget map"""

    bl_idname = "object.wingfit_retarget_match"
    bl_label = "Auto-match Wing Bones"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.StringProperty(name="Wing", description="The imported wingfit armature; empty: the scene's")

    def execute(self, context):
        target = _target(context)
        try:
            source = find_source(context, self.source)
        except RetargetError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        mapping = auto_match([b.name for b in source.data.bones], [b.name for b in target.data.bones], fit_side(context))
        write_map(target, mapping)
        missing = [b.name for b in source.data.bones if b.name not in mapping]
        note = f"; unmatched: {', '.join(missing)}" if missing else ""
        self.report({"INFO"}, f"wingfit: {len(mapping)} of {len(source.data.bones)} wing bones matched on {target.name}{note}")
        return {"FINISHED"}


class WINGFIT_OT_retarget_save_preset(_OnTarget, bpy.types.Operator, ExportHelper):
    """Save the active armature's retarget map as a JSON preset"""

    bl_idname = "object.wingfit_retarget_save_preset"
    bl_label = "Save Retarget Map"

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        target = _target(context)
        try:
            mapping = read_map(target)
        except RetargetError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if mapping is None:
            self.report({"ERROR"}, f"{target.name} has no retarget map yet: auto-match or load one first")
            return {"CANCELLED"}
        path = pathlib.Path(bpy.path.abspath(self.filepath))
        preset = {"format": PRESET_FORMAT, "version": PRESET_VERSION, "target": target.name, "map": mapping}
        try:
            path.write_text(json.dumps(preset, indent=2) + "\n")
        except OSError as e:
            self.report({"ERROR"}, f"could not write {path}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"wingfit: retarget map of {target.name} saved to {path}")
        return {"FINISHED"}


def read_preset(path):
    try:
        preset = json.loads(pathlib.Path(path).read_text())
    except (OSError, ValueError) as e:
        raise RetargetError(f"could not read the retarget preset {path}: {e}") from e
    if not isinstance(preset, dict) or preset.get("format") != PRESET_FORMAT:
        raise RetargetError(f"{path} is not a wingfit retarget preset (its \"format\" is not \"{PRESET_FORMAT}\")")
    if preset.get("version") != PRESET_VERSION:
        raise RetargetError(f"{path}: retarget preset version {preset.get('version')}; this add-on reads version {PRESET_VERSION}")
    return check_map(preset.get("map"), str(path))


class WINGFIT_OT_retarget_load_preset(_OnTarget, bpy.types.Operator, ImportHelper):
    """Load a JSON retarget preset as the active armature's retarget map"""

    bl_idname = "object.wingfit_retarget_load_preset"
    bl_label = "Load Retarget Map"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})
    source: bpy.props.StringProperty(name="Wing", description="The imported wingfit armature; empty: the scene's")

    def execute(self, context):
        target = _target(context)
        path = bpy.path.abspath(self.filepath)
        try:
            mapping = read_preset(path)
            # Checked now, so a preset for another rig is refused before it replaces the map.
            resolve(mapping, find_source(context, self.source), target, fit_side(context))
        except RetargetError as e:
            self.report({"ERROR"}, f"{e} (preset {path})")
            return {"CANCELLED"}
        write_map(target, mapping)
        self.report({"INFO"}, f"wingfit: retarget map of {target.name} loaded from {path}")
        return {"FINISHED"}


class WINGFIT_OT_retarget_set_bone(_OnTarget, bpy.types.Operator):
    """Choose which bone of the active armature follows a wingfit bone"""

    bl_idname = "object.wingfit_retarget_set_bone"
    bl_label = "Set Retarget Bone"
    bl_options = {"REGISTER", "UNDO"}

    wing_bone: bpy.props.StringProperty(name="Wing bone")
    bone: bpy.props.StringProperty(name="Bone", description="Empty: the wing bone is not retargeted")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        self.layout.label(text=f"wingfit {self.wing_bone} drives")
        self.layout.prop_search(self, "bone", _target(context).data, "bones", text="")

    def execute(self, context):
        target = _target(context)
        if self.bone and self.bone not in target.data.bones:
            self.report({"ERROR"}, f"{target.name} has no bone '{self.bone}'")
            return {"CANCELLED"}
        try:
            mapping = read_map(target) or {}
        except RetargetError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        mapping[self.wing_bone] = self.bone
        write_map(target, mapping)
        return {"FINISHED"}


class WINGFIT_OT_retarget(_OnTarget, bpy.types.Operator):
    """Bake the imported wing take onto the active armature through its retarget map (auto-matched when it has none)"""

    bl_idname = "object.wingfit_retarget"
    bl_label = "Retarget Wing Take"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.StringProperty(name="Wing", description="The imported wingfit armature; empty: the scene's")
    span: bpy.props.EnumProperty(
        name="Frames",
        items=[("TAKE", "Whole take", "Every frame of the take"), ("CYCLE", "One wingbeat", "The frames of one full wingbeat cycle (report.json)")],
        default="TAKE",
    )
    cycle: bpy.props.IntProperty(name="Wingbeat", description="Which full cycle, from 1", default=1, min=1)
    travel: bpy.props.BoolProperty(
        name="Travel",
        description="The bone mapped from wingfit's body bone moves through space as the fitted bird does; off: it only turns",
        default=True,
    )

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.prop_search(self, "source", context.scene, "objects")
        layout.prop(self, "span")
        if self.span == "CYCLE":
            layout.prop(self, "cycle")
        layout.prop(self, "travel")

    def execute(self, context):
        target = _target(context)
        try:
            source = find_source(context, self.source)
            action, pairs, frames = retarget(context, source, target, self.span, self.cycle, self.travel)
        except RetargetError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wingfit: {len(pairs)} bones of {target.name} keyed on frames {frames[0]}-{frames[-1]} in action '{action.name}'")
        return {"FINISHED"}


class WINGFIT_PT_retarget(bpy.types.Panel):
    """The active armature's retarget map, in Object properties."""

    bl_label = "wingfit Retarget"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _target(context) is not None

    def draw(self, context):
        layout = self.layout
        target = _target(context)
        try:
            mapping = read_map(target)
        except RetargetError as e:
            layout.label(text=str(e), icon="ERROR")
            mapping = None
        row = layout.row(align=True)
        row.operator(WINGFIT_OT_retarget_match.bl_idname, text="Auto-match")
        row.operator(WINGFIT_OT_retarget_load_preset.bl_idname, text="Load", icon="FILEBROWSER")
        row.operator(WINGFIT_OT_retarget_save_preset.bl_idname, text="Save", icon="FILE_TICK")
        if mapping:
            col = layout.column(align=True)
            for wing_bone, bone in mapping.items():
                r = col.row(align=True)
                r.label(text=wing_bone)
                op = r.operator(WINGFIT_OT_retarget_set_bone.bl_idname, text=bone or "(not retargeted)", icon="BONE_DATA" if not bone or bone in target.data.bones else "ERROR")
                op.wing_bone, op.bone = wing_bone, bone or ""
        layout.operator(WINGFIT_OT_retarget.bl_idname, icon="ACTION")


def menu_animation(self, context):
    self.layout.operator(WINGFIT_OT_retarget.bl_idname, text="Retarget Wing Take")


_classes = (
    WINGFIT_OT_retarget_match,
    WINGFIT_OT_retarget_save_preset,
    WINGFIT_OT_retarget_load_preset,
    WINGFIT_OT_retarget_set_bone,
    WINGFIT_OT_retarget,
    WINGFIT_PT_retarget,
)


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.VIEW3D_MT_object_animation.append(menu_animation)


def unregister():
    bpy.types.VIEW3D_MT_object_animation.remove(menu_animation)
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
