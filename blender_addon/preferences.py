"""The add-on's preferences: where the wingfit binary is, and the rig used when a session names
none of its own."""

import bpy

from . import runner


class WingfitPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    binary: bpy.props.StringProperty(
        name="wingfit binary",
        description="Path to the wingfit binary; empty: found on PATH, in $WINGFIT_BIN, or in the checkout's target/release",
        subtype="FILE_PATH",
        default="",
    )
    default_rig: bpy.props.StringProperty(
        name="Default rig",
        description="Rig TOML for sessions that do not name one",
        subtype="FILE_PATH",
        default="",
    )

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "binary")
        try:
            col.label(text=f"Using {runner.find_binary(self.binary)}", icon="CHECKMARK")
        except runner.WingfitError as e:
            col.label(text=str(e), icon="ERROR")
        col.prop(self, "default_rig")


def prefs(context=None):
    context = context or bpy.context
    return context.preferences.addons[__package__].preferences


def binary(context=None):
    return runner.find_binary(prefs(context).binary)


def register():
    bpy.utils.register_class(WingfitPreferences)


def unregister():
    bpy.utils.unregister_class(WingfitPreferences)
