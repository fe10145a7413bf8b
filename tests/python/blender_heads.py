"""Run with Blender's Python (bpy): import a wing.glb or wing.usda and print, as JSON, the world
position of the humerus, forearm and manus bone heads at the given frames, and the evaluated
vertices of the marker mesh (when the file has one named "marker mesh").

    python blender_heads.py FILE FPS FRAME [FRAME ...]
"""

import json
import sys

import bpy

path, fps, frames = sys.argv[1], int(sys.argv[2]), [int(f) for f in sys.argv[3:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
# Blender's importers place time t at frame t x the scene's rate: one scene frame per capture frame.
scene.render.fps = fps
if path.endswith(".glb"):
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.wm.usd_import(filepath=path)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
out = {"blender": ".".join(map(str, bpy.app.version)), "armatures": [a.name for a in armatures], "heads": {}}
arm = armatures[0]
for f in frames:
    scene.frame_set(f)
    out["heads"][f] = {b: list(arm.matrix_world @ arm.pose.bones[b].head) for b in ("humerus", "forearm", "manus")}
    mesh = bpy.data.objects.get("marker mesh")
    if mesh is not None:
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        out.setdefault("marker_mesh", {})[f] = [list(ev.matrix_world @ v.co) for v in ev.data.vertices]
print("HEADS " + json.dumps(out))
