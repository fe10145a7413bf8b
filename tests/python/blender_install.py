"""In Blender's Python: install the wingfit extension from its folder, as a user does (a zip of
the folder through the extensions installer), pointed at the binary the suite tests ($WINGFIT_BIN,
else this checkout's)."""

import os
import pathlib
import sys
import zipfile

import bpy

ROOT = pathlib.Path(__file__).resolve().parents[2]
# As conftest.py finds it: a build with its own CARGO_TARGET_DIR is tested through $WINGFIT_BIN.
BINARY = os.environ.get("WINGFIT_BIN", str(ROOT / "target" / "release" / "wingfit"))


def install_addon(work):
    """Installs and enables the extension; returns its module."""
    package = pathlib.Path(work) / "wingfit_addon.zip"
    with zipfile.ZipFile(package, "w") as z:
        for f in (ROOT / "blender_addon").rglob("*"):
            if f.is_file() and "__pycache__" not in f.parts:
                z.write(f, f.relative_to(ROOT / "blender_addon"))
    bpy.ops.extensions.package_install_files(filepath=str(package), repo="user_default", enable_on_install=True)
    name = next(m for m in bpy.context.preferences.addons.keys() if m.endswith("wingfit"))
    bpy.context.preferences.addons[name].preferences.binary = BINARY
    return sys.modules[name]
