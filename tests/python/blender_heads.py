"""Run with Blender's Python (bpy): import a wing.glb, wing.usda or wing.bvh and print, as JSON,
the world position of the humerus, forearm and manus bone heads at the given frames, every bone's
rest length, and the evaluated vertices of the marker mesh (when the file has one named
"marker mesh"). A BVH's first row is the take's frame FIRST (its first fitted frame).

    python blender_heads.py FILE FPS FIRST FRAME [FRAME ...]
"""

import json
import sys

import bpy

path, fps, first, frames = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), [int(f) for f in sys.argv[4:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
# Blender's importers place time t at frame t x the scene's rate: one scene frame per capture frame.
scene.render.fps = fps
late = 0
if path.endswith(".glb"):
    bpy.ops.import_scene.gltf(filepath=path)
elif path.endswith(".bvh"):
    # The importer's default axes (forward -Z, up Y) turn the BVH's Y up back into Z up. It
    # starts the rows at frame 1 at the earliest (import_bvh.py clamps frame_start), so a take
    # fitted from frame 0 plays one frame late.
    bpy.ops.import_anim.bvh(filepath=path, frame_start=first, use_fps_scale=False)
    late = max(first, 1) - first
else:
    bpy.ops.wm.usd_import(filepath=path)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
out = {"blender": ".".join(map(str, bpy.app.version)), "armatures": [a.name for a in armatures], "heads": {}}
arm = armatures[0]


def rig_name(bone):
    """The rig's name of an imported bone: the glb keeps it in the bone's `bone` property; the
    USD importer keeps only the joint's name (`humerus_R`), whose side suffix is dropped."""
    if "bone" in bone.bone:
        return bone.bone["bone"]
    return bone.name[:-2] if bone.name[-2:] in ("_R", "_L", ".R", ".L") else bone.name


# The fitted wing's bones by rig name; a full bird's mirrored wing (flagged `estimated` in the
# glb, listed after the fitted wing in the BVH and USD) does not take their place.
bones = {}
for b in arm.pose.bones:
    if "estimated" not in b.bone:
        bones.setdefault(rig_name(b), b)
out["names"] = sorted(b.name for b in arm.pose.bones)
out["lengths"] = {b.name: b.length for b in arm.data.bones}
for f in frames:
    scene.frame_set(f + late)
    out["heads"][f] = {b: list(arm.matrix_world @ bones[b].head) for b in ("humerus", "forearm", "manus")}
    out.setdefault("all_heads", {})[f] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
    mesh = bpy.data.objects.get("marker mesh")
    if mesh is not None:
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        out.setdefault("marker_mesh", {})[f] = [list(ev.matrix_world @ v.co) for v in ev.data.vertices]
print("HEADS " + json.dumps(out))
