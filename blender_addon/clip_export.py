"""File > Export > Wing clip (.glb): the full take or one looping wingbeat, in real time or in slow
motion, written by the binary's own exporter from the fit the scene was imported from, so Blender
users get the validated file. It exports the fit as wingfit computed it, not the scene: edits made
in Blender (NLA layers, keys, a retarget) are not in the clip, and the dialog says so. The binary
judges aliasing; the dialog shows its refusal."""

import bpy
from bpy_extras.io_utils import ExportHelper

from . import preferences, runner

# The slow-motion presets: the rate the slowed clip is keyed at.
SLOW_RATES = {"SLOW24": 24.0, "SLOW25": 25.0, "SLOW30": 30.0}


def export_args(fit_dir, out, loop_cycle=0, fps=0.0, max_error=0.0, time_scale=0.0, allow_alias=False):
    args = ["export", fit_dir, "--format", "glb", "--out", out]
    if loop_cycle > 0:
        args += ["--loop", loop_cycle]
    if time_scale > 0:
        args += ["--time-scale", f"{time_scale:g}"]
    if fps > 0:
        args += ["--fps", f"{fps:g}"]
    if max_error > 0:
        args += ["--max-error", max_error]
    if allow_alias:
        args += ["--allow-alias"]
    return args


def auto_time_scale(capture_fps, rate):
    """The slow-down that shows each captured frame once at `rate`: the wingbeat as the camera saw it."""
    return capture_fps / rate


def _speed_changed(self, context):
    # The slow-down shown is the one the preset implies, for the user to change if they want.
    rate = SLOW_RATES.get(self.speed)
    if rate and context and "wingfit_capture_fps" in context.scene:
        self.time_scale = auto_time_scale(context.scene["wingfit_capture_fps"], rate)


class WINGFIT_OT_export_clip(bpy.types.Operator, ExportHelper):
    """Write the fit as wingfit computed it (not the scene: edits made in Blender are left out) as a glTF clip, with wingfit's exporter"""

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
    speed: bpy.props.EnumProperty(
        name="Speed",
        items=[
            ("REAL", "Real time", "As long as the capture, keyed at the frame rate below"),
            ("SLOW24", "Slow motion at 24 fps", "N times longer than the capture, keyed at 24 fps"),
            ("SLOW25", "Slow motion at 25 fps", "N times longer than the capture, keyed at 25 fps"),
            ("SLOW30", "Slow motion at 30 fps", "N times longer than the capture, keyed at 30 fps"),
        ],
        default="REAL",
        update=_speed_changed,
    )
    time_scale: bpy.props.FloatProperty(
        name="Slow-down (N)",
        description="How many times longer the clip lasts than the capture; 0: capture fps / clip fps, each captured frame shown once",
        default=0.0,
        min=0.0,
        max=1000.0,
    )
    allow_alias: bpy.props.BoolProperty(
        name="Allow aliasing",
        description="Export even when the clip's rate is under twice the slowed wingbeat's, which the binary otherwise refuses",
        default=False,
    )
    fps: bpy.props.FloatProperty(name="Frame rate", description="Resample (real time); 0: the capture's", default=0.0, min=0.0)
    max_error: bpy.props.FloatProperty(name="Max error (mm, deg)", description="Keyframe reduction bound; 0: every frame", default=0.0, min=0.0)

    @classmethod
    def poll(cls, context):
        return "wingfit_fit" in context.scene

    def draw(self, context):
        layout = self.layout
        # The binary reads the fit folder, and nothing of the scene: an animator must not expect
        # their layers in the file.
        col = layout.column(align=True)
        col.label(text="Exports the fit as wingfit computed it,", icon="INFO")
        col.label(text="not the scene: Blender edits are left out.")
        layout.prop(self, "clip")
        if self.clip == "LOOP":
            layout.prop(self, "cycle")
        layout.prop(self, "speed")
        if self.speed == "REAL":
            layout.prop(self, "fps")
        else:
            layout.prop(self, "time_scale")
        layout.prop(self, "allow_alias")
        layout.prop(self, "max_error")

    def rate_and_scale(self, context):
        """(--fps, --time-scale) for the dialog's choice; 0 for an option not given."""
        rate = SLOW_RATES.get(self.speed)
        if rate is None:
            return self.fps, 0.0
        scale = self.time_scale or auto_time_scale(context.scene.get("wingfit_capture_fps", rate), rate)
        return rate, scale

    def execute(self, context):
        fps, time_scale = self.rate_and_scale(context)
        try:
            out = runner.run(
                preferences.binary(context),
                *export_args(
                    context.scene["wingfit_fit"],
                    bpy.path.abspath(self.filepath),
                    self.cycle if self.clip == "LOOP" else 0,
                    fps,
                    self.max_error,
                    time_scale,
                    self.allow_alias,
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
