"""File > Export > Wing clip (.glb): the full take or one looping wingbeat, written by the binary's
own exporter from the fit the scene was imported from, so Blender users get the validated file."""

import bpy
from bpy_extras.io_utils import ExportHelper

from . import preferences, runner


def export_args(fit_dir, out, loop_cycle=0, fps=0.0, max_error=0.0):
    args = ["export", fit_dir, "--format", "glb", "--out", out]
    if loop_cycle > 0:
        args += ["--loop", loop_cycle]
    if fps > 0:
        args += ["--fps", fps]
    if max_error > 0:
        args += ["--max-error", max_error]
    return args


class WINGFIT_OT_export_clip(bpy.types.Operator, ExportHelper):
    """Write the imported wing capture as a glTF clip with wingfit's exporter"""

    bl_idname = "export_scene.wingfit_clip"
    bl_label = "Export Wing Clip"

    filename_ext = ".glb"
    filter_glob: bpy.props.StringProperty(default="*.glb", options={"HIDDEN"})
    clip: bpy.props.EnumProperty(
        name="Clip",
        items=[("TAKE", "Full take", "Every frame of the capture"), ("LOOP", "Looping wingbeat", "One seamless wingbeat cycle")],
        default="TAKE",
    )
    cycle: bpy.props.IntProperty(name="Wingbeat", description="Which full cycle, from 1", default=1, min=1)
    fps: bpy.props.FloatProperty(name="Frame rate", description="Resample; 0: the capture's", default=0.0, min=0.0)
    max_error: bpy.props.FloatProperty(name="Max error (mm, deg)", description="Keyframe reduction bound; 0: every frame", default=0.0, min=0.0)

    @classmethod
    def poll(cls, context):
        return "wingfit_fit" in context.scene

    def execute(self, context):
        try:
            out = runner.run(
                preferences.binary(context),
                *export_args(
                    context.scene["wingfit_fit"],
                    bpy.path.abspath(self.filepath),
                    self.cycle if self.clip == "LOOP" else 0,
                    self.fps,
                    self.max_error,
                ),
            )
        except runner.WingfitError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, out.strip() or "wingfit: exported")
        return {"FINISHED"}


def menu_export(self, context):
    self.layout.operator(WINGFIT_OT_export_clip.bl_idname, text="Wing clip (.glb)")


def register():
    bpy.utils.register_class(WINGFIT_OT_export_clip)
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
    bpy.utils.unregister_class(WINGFIT_OT_export_clip)
