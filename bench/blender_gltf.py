"""Compare wingfit's glb with Blender's own glTF exporter writing the same animation.

Run with Blender's Python (the suite's .venv-blender-5.0):

    .venv-blender-5.0/bin/python bench/blender_gltf.py FIT_DIR [--fps 500]

It times `wingfit export FIT_DIR` (the binary at target/release/wingfit), imports that glb into
Blender, exports it again with Blender's glTF exporter (baking the animation at the capture rate),
and prints both sizes and times.
"""

import argparse
import pathlib
import subprocess
import sys
import tempfile
import time

import bpy

ROOT = pathlib.Path(__file__).resolve().parents[1]

parser = argparse.ArgumentParser()
parser.add_argument("fit_dir")
parser.add_argument("--fps", type=int, default=500)
parser.add_argument("--repeat", type=int, default=5)
a = parser.parse_args()

out = pathlib.Path(tempfile.mkdtemp())
ours = out / "wingfit.glb"
times = []
for _ in range(a.repeat):
    t = time.perf_counter()
    subprocess.run([str(ROOT / "target" / "release" / "wingfit"), "export", a.fit_dir, "--out", str(ours)], check=True, capture_output=True)
    times.append(time.perf_counter() - t)
wingfit_s = min(times)

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = a.fps
bpy.ops.import_scene.gltf(filepath=str(ours))
theirs = out / "blender.glb"
times = []
for _ in range(a.repeat):
    t = time.perf_counter()
    bpy.ops.export_scene.gltf(filepath=str(theirs), export_format="GLB", export_animations=True, export_force_sampling=True)
    times.append(time.perf_counter() - t)
blender_s = min(times)

print(f"wingfit export (whole process): {ours.stat().st_size:>9} bytes  {wingfit_s * 1e3:8.1f} ms")
print(f"Blender glTF exporter:          {theirs.stat().st_size:>9} bytes  {blender_s * 1e3:8.1f} ms")
sys.stdout.flush()
