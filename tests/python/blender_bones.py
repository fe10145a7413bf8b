"""Run with Blender's Python (bpy): import a glb and print, as JSON, the world position of every
bone's head and tail at every scene frame from FIRST to LAST (one scene frame per capture frame).

    python blender_bones.py FILE FPS FIRST LAST
"""

import json
import sys

import bpy

path, fps, first, last = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = fps
bpy.ops.import_scene.gltf(filepath=path)
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
out = {}
for f in range(first, last + 1):
    scene.frame_set(f)
    out[f] = {b.name: [list(arm.matrix_world @ b.head), list(arm.matrix_world @ b.tail)] for b in arm.pose.bones}
print("BONES " + json.dumps(out))
