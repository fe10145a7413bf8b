"""Run with Blender's Python (bpy): make a Blender camera from one `wingfit cameras --json` entry
and print, as JSON, where it projects the given world points, in pixels from the top-left corner.

    python blender_camera_project.py CAMERA.json POINTS.json
"""

import json
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Matrix, Vector

cam_spec = json.load(open(sys.argv[1]))
points = json.load(open(sys.argv[2]))
b = cam_spec["blender"]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
data = bpy.data.cameras.new("cam")
data.sensor_fit = b["sensor_fit"]
data.sensor_width = b["sensor_width_mm"]
data.lens = b["lens_mm"]
data.shift_x, data.shift_y = b["shift_x"], b["shift_y"]
obj = bpy.data.objects.new("cam", data)
scene.collection.objects.link(obj)
rot = Matrix(b["rotation"])
obj.matrix_world = Matrix.Translation(Vector(b["location"])) @ rot.to_4x4()
scene.camera = obj
scene.render.resolution_x, scene.render.resolution_y = b["resolution"]
scene.render.resolution_percentage = 100
scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = b["pixel_aspect"]
bpy.context.view_layer.update()
w, h = b["resolution"]
out = []
for p in points:
    c = world_to_camera_view(scene, obj, Vector(p))
    out.append([c.x * w, (1 - c.y) * h])
print("PIXELS " + json.dumps(out))
