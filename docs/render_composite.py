"""Run with Blender's Python (bpy): the add-on imports the bundled sample and renders the
composite (the wing from camera 1 over its footage) for one frame, cropped to the bird.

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
bpy.ops.import_scene.wingfit_session(filepath=str(ROOT / "examples" / "sample" / "session.toml"), fit_dir=str(work / "fit"))
scene = bpy.context.scene
side = next(c for c in addon.compositing.wingfit_cameras(scene) if c.data["wingfit_camera"] == "side")
addon.compositing.render_frames(scene, side, work / "composite", [frame])
