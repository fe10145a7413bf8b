"""Run with Blender's Python (bpy, any tested line): install the wingfit extension, import the sample
with "Full bird (the other wing, body and tail)", import it again (the same option, the wing alone, the
full bird once more), and report, as JSON on a line starting "BIRD ", what the tests check.

    python blender_full_bird_check.py SESSION.toml WORK_DIR FRAME [FRAME ...]
"""

import json
import pathlib
import sys

import bpy
from blender_install import install_addon

session, work, frames = sys.argv[1], pathlib.Path(sys.argv[2]), [int(f) for f in sys.argv[3:]]
out = {"blender": ".".join(map(str, bpy.app.version))}

bpy.ops.wm.read_factory_settings(use_empty=True)
addon = install_addon(work)
ci = addon.capture_import
scene = bpy.context.scene
fit = work / "fit"


def state():
    """The scene's armatures, and the first one's bones, flags, collections and heads."""
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    arm = armatures[0]
    heads, body = {}, {}
    shape = scene.objects.get("bird body")
    for f in frames:
        scene.frame_set(f)
        heads[f] = {pb.name: list(arm.matrix_world @ pb.head) for pb in arm.pose.bones}
        if shape is not None:
            # The body as posed (skinned on the body bone), in world space.
            ev = shape.evaluated_get(bpy.context.evaluated_depsgraph_get())
            mesh = ev.to_mesh()
            body[f] = [list(ev.matrix_world @ v.co) for v in mesh.vertices]
            ev.to_mesh_clear()
    return {
        "armatures": [a.name for a in armatures],
        "arm": arm,
        "bones": sorted(b.name for b in arm.data.bones),
        "estimated": {pb.name: pb["wingfit_estimated"] for pb in arm.pose.bones if "wingfit_estimated" in pb},
        "status": sorted(pb.name for pb in arm.pose.bones if "wingfit_status" in pb),
        "lengths": {b.name: b.length for b in arm.data.bones},
        "collections": {c.name: sorted(b.name for b in c.bones) for c in arm.data.collections},
        "rig_bones": ci.rig_bones(arm),
        "heads": heads,
        "body": body,
        "objects": sorted(o.name for o in scene.objects),
        "full_bird": scene.get("wingfit_full_bird"),
        "glb_extras_on_scene": "full_bird" in scene,
        "actions": sorted(a.name for a in bpy.data.actions),
        "fit_files": sorted(p.name for p in fit.iterdir()),
    }


def imported(**options):
    result = list(bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(fit), **options))
    s = state()
    s["import"] = result
    return s


first = imported(full_bird=True)
out["first"] = {k: v for k, v in first.items() if k != "arm"}
# Again with the same option and fit folder, then the wing alone, then the full bird once more:
# each updates the same armature in place.
steps = {"again": {"full_bird": True}, "wing_only": {}, "bird_again": {"full_bird": True}}
for name, options in steps.items():
    s = imported(**options)
    s["same_armature"] = s.pop("arm") == first["arm"]
    s.pop("heads")
    s.pop("body")
    out[name] = s
print("BIRD " + json.dumps(out))
