"""Compositing the rendered wing over a camera's footage (a Blender 5.0 compositor node group:
film transparent, the render alpha-over the footage sequence, scaled to the render's size), and
"Render overlay", which renders a frame range from one camera to files, in the UI or headless,
and leaves every scene setting it touched as it found it."""

import contextlib
import pathlib

import bpy

from .capture_import import apply_camera_resolution


def wingfit_cameras(scene):
    return [o for o in scene.objects if o.type == "CAMERA" and "wingfit_resolution" in o.data]


def composite_group(camera):
    """The node group putting the render over `camera`'s footage (or passing the render through
    when the camera has none)."""
    name = f"wingfit over {camera.data['wingfit_camera']}"
    tree = bpy.data.node_groups.get(name)
    if tree is not None:
        return tree
    tree = bpy.data.node_groups.new(name, "CompositorNodeTree")
    tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    layers = tree.nodes.new("CompositorNodeRLayers")
    out = tree.nodes.new("NodeGroupOutput")
    footage = bpy.data.images.get(camera.data.get("wingfit_footage", ""))
    if footage is None:
        tree.links.new(layers.outputs["Image"], out.inputs[0])
        return tree
    src = tree.nodes.new("CompositorNodeImage")
    src.image = footage
    src.frame_start = 0
    src.frame_offset = footage["wingfit_frame_offset"]
    src.frame_duration = footage["wingfit_frames"]
    # The footage follows the render's size, so a preview at any resolution percentage (or a
    # camera resized by hand) composites the whole frame rather than a crop of its centre.
    scale = tree.nodes.new("CompositorNodeScale")
    scale.inputs["Type"].default_value = "Render Size"
    scale.inputs["Frame Type"].default_value = "Stretch"
    tree.links.new(src.outputs["Image"], scale.inputs["Image"])
    over = tree.nodes.new("CompositorNodeAlphaOver")
    tree.links.new(scale.outputs["Image"], over.inputs["Background"])
    tree.links.new(layers.outputs["Image"], over.inputs["Foreground"])
    tree.links.new(over.outputs["Image"], out.inputs[0])
    return tree


# Every scene setting `prepare` and `render_frames` change, as attribute paths from the scene.
TOUCHED = (
    "camera",
    "frame_current",
    "render.resolution_x",
    "render.resolution_y",
    "render.pixel_aspect_x",
    "render.pixel_aspect_y",
    "render.engine",
    "render.film_transparent",
    "render.filepath",
    "render.use_compositing",
    "render.image_settings.file_format",
    "render.image_settings.color_mode",
    "view_settings.view_transform",
    "view_settings.look",
    "display.shading.light",
    "display.shading.color_type",
    "compositing_node_group",
)


def _resolve(scene, path):
    *parents, name = path.split(".")
    owner = scene
    for p in parents:
        owner = getattr(owner, p)
    return owner, name


def snapshot(scene):
    """The scene's values of `TOUCHED`, by path."""
    return {path: getattr(*_resolve(scene, path)) for path in TOUCHED}


@contextlib.contextmanager
def scene_kept(scene):
    """Restores every setting of `TOUCHED` on leaving, however the block ends."""
    before = snapshot(scene)
    applied = scene.get("wingfit_applied_camera")
    try:
        yield
    finally:
        for path, value in before.items():
            owner, name = _resolve(scene, path)
            if getattr(owner, name) != value:
                setattr(owner, name, value)
        if applied is None:
            scene.pop("wingfit_applied_camera", None)
        else:
            scene["wingfit_applied_camera"] = applied
        # The frame is put back with frame_set so that the depsgraph shows that frame again.
        scene.frame_set(before["frame_current"])


def prepare(scene, camera, engine="BLENDER_WORKBENCH", footage=True):
    """Makes `camera` the scene's, at its own resolution (at the scene's resolution percentage),
    with a transparent film composited over its footage; the view transform is Standard so the
    footage keeps its colours. It changes only settings listed in `TOUCHED`."""
    scene.camera = camera
    apply_camera_resolution(scene, force=True)
    scene.render.engine = engine
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    if engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light = "FLAT"
        shading.color_type = "OBJECT"
    # Blender 5.0's compositor: a node group on the scene (the manifest requires 5.0).
    scene.compositing_node_group = composite_group(camera) if footage else None
    scene.render.use_compositing = footage


def render_frames(scene, camera, directory, frames, engine="BLENDER_WORKBENCH", footage=True):
    """Renders `frames` from `camera` into DIRECTORY/CAMERA_00000.png at the scene's resolution
    percentage; returns the paths. The scene's settings are as before afterwards."""
    directory = pathlib.Path(bpy.path.abspath(str(directory)))
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    with scene_kept(scene):
        prepare(scene, camera, engine, footage)
        for f in frames:
            scene.frame_set(f)
            path = directory / f"{camera.data['wingfit_camera']}_{f:05d}.png"
            scene.render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            paths.append(str(path))
    return paths


def _camera_items(self, context):
    return [(o.name, o.data["wingfit_camera"], "") for o in wingfit_cameras(context.scene)] or [("", "no wingfit cameras", "")]


class WINGFIT_OT_render_overlay(bpy.types.Operator):
    """Render the wing from one wingfit camera over its footage, frame by frame, to PNG files"""

    bl_idname = "render.wingfit_overlay"
    bl_label = "Render Overlay"

    camera: bpy.props.EnumProperty(name="Camera", items=_camera_items)
    directory: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH", default="//overlay")
    frame_start: bpy.props.IntProperty(name="First frame", default=0, min=0)
    frame_end: bpy.props.IntProperty(name="Last frame", default=-1, description="-1: the scene's last frame")
    engine: bpy.props.EnumProperty(
        name="Engine",
        items=[("BLENDER_WORKBENCH", "Workbench", "Fast, flat colours"), ("BLENDER_EEVEE", "EEVEE", "Lit, slower")],
        default="BLENDER_WORKBENCH",
    )
    footage: bpy.props.BoolProperty(name="Over footage", default=True)

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        scene = context.scene
        camera = scene.objects.get(self.camera)
        if camera is None or camera.type != "CAMERA":
            self.report({"ERROR"}, "wingfit: choose a camera made by the wingfit import")
            return {"CANCELLED"}
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        if end < self.frame_start:
            self.report({"ERROR"}, f"wingfit: frames {self.frame_start}..{end} are empty")
            return {"CANCELLED"}
        paths = render_frames(scene, camera, self.directory, range(self.frame_start, end + 1), self.engine, self.footage)
        self.report({"INFO"}, f"wingfit: rendered {len(paths)} frames to {bpy.path.abspath(self.directory)}")
        return {"FINISHED"}


def menu_render(self, context):
    self.layout.operator(WINGFIT_OT_render_overlay.bl_idname, text="wingfit overlay")


def register():
    bpy.utils.register_class(WINGFIT_OT_render_overlay)
    bpy.types.TOPBAR_MT_render.append(menu_render)


def unregister():
    bpy.types.TOPBAR_MT_render.remove(menu_render)
    bpy.utils.unregister_class(WINGFIT_OT_render_overlay)
