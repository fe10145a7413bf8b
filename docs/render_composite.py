"""Run with Blender's Python (bpy): the add-on imports the bundled sample and renders the
composite (the wing from camera 1 over its footage) for one frame; then imports it again as the
full bird ("Full bird (the other wing, body and tail)", which updates the session in place) and renders
that with EEVEE over the footage of both cameras: the side camera sees the body and tail, the rear
one the mirrored wing, hidden behind the fitted one from the side.

    BLENDER_USER_RESOURCES=TMP .venv-blender-5.0/bin/python docs/render_composite.py WORK_DIR FRAME
"""

import pathlib
import sys

import bpy

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "python"))
from blender_install import ROOT, install_addon  # noqa: E402

work, frame = pathlib.Path(sys.argv[1]), int(sys.argv[2])
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = install_addon(work)
session = str(ROOT / "examples" / "sample" / "session.toml")
bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "fit"))
scene = bpy.context.scene
side = next(c for c in addon.compositing.wingfit_cameras(scene) if c.data["wingfit_camera"] == "side")
addon.compositing.render_frames(scene, side, work / "composite", [frame])

bpy.ops.import_scene.wingfit_session(filepath=session, fit_dir=str(work / "fit"), full_bird=True)
# The glb's own materials are a blackbird's black, which the sample's dark synthetic footage would
# swallow: each mesh gets a plain one in its object colour (the overlay's) instead, and the wing
# surface, hidden from the overlay, shows the feathers' vanes on both wings.
scene.objects["wing surface"].hide_render = False
for o in scene.objects:
    if o.type == "MESH" and not o.hide_render:
        o.data.materials.clear()
        # A new material has its Principled BSDF from 5.0 on, the line this script runs on.
        mat = bpy.data.materials.new(f"docs {o.data.name}")
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = o.color
        bsdf.inputs["Roughness"].default_value = 0.6
        o.data.materials.append(mat)
# An empty file has no world and no light: a sun from above and in front of the side camera, and
# a grey sky for the shadowed side.
world = bpy.data.worlds.new("docs sky")
world.color = (0.35, 0.35, 0.35)
scene.world = world
sun = bpy.data.objects.new("docs sun", bpy.data.lights.new("docs sun", "SUN"))
sun.data.energy = 3.0
sun.rotation_euler = (0.6, 0.0, 0.8)
scene.collection.objects.link(sun)
scene.eevee.taa_render_samples = 16
# EEVEE renders headless here through software EGL (no GPU): slow, a couple of minutes, mostly
# compiling shaders.
for cam in addon.compositing.wingfit_cameras(scene):
    addon.compositing.render_frames(scene, cam, work / "full_bird", [frame], engine=addon.compositing.EEVEE)
