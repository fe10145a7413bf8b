"""Compositing the rendered wing over a camera's footage (film transparent, the render
alpha-over the footage sequence, scaled to the render's size), and "Render overlay", which renders
a frame range from one camera to files, in the UI or headless. It renders a scene of its own that
shares the animator's objects, so no setting of the animator's scene is touched."""

import contextlib
import pathlib

import bpy

from .capture_import import apply_camera_resolution

# Blender 5.0 gives the compositor a node group on the scene (`compositing_node_group`); 4.2 to 4.5
# keep a node tree inside the scene, switched on by `use_nodes`.
COMPOSITOR_GROUP = "compositing_node_group" in bpy.types.Scene.bl_rna.properties
# Scale's mode and fit: node properties up to 4.5, input sockets from 5.0.
SCALE_SOCKETS = "space" not in bpy.types.CompositorNodeScale.bl_rna.properties
# EEVEE's engine name: 4.2 to 4.5 call the new EEVEE BLENDER_EEVEE_NEXT, 5.0 BLENDER_EEVEE again.
EEVEE = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE"


def wingfit_cameras(scene):
    return [o for o in scene.objects if o.type == "CAMERA" and "wingfit_resolution" in o.data]


def overlay_nodes(tree, scene, camera, output):
    """Adds to `tree` the nodes putting `scene`'s render over `camera`'s footage, into `output`
    (or passing the render through when the camera has none)."""
    layers = tree.nodes.new("CompositorNodeRLayers")
    # Named outright: a new node takes the context's scene (on 4.2 and 5.0 alike), the
    # animator's, and the compositor would render that one too.
    layers.scene = scene
    footage = bpy.data.images.get(camera.data.get("wingfit_footage", ""))
    if footage is None:
        tree.links.new(layers.outputs["Image"], output)
        return
    src = tree.nodes.new("CompositorNodeImage")
    src.image = footage
    src.frame_start = 0
    src.frame_offset = footage["wingfit_frame_offset"]
    src.frame_duration = footage["wingfit_frames"]
    # The footage follows the render's size, so a preview at any resolution percentage (or a
    # camera resized by hand) composites the whole frame rather than a crop of its centre.
    scale = tree.nodes.new("CompositorNodeScale")
    if SCALE_SOCKETS:
        scale.inputs["Type"].default_value = "Render Size"
        scale.inputs["Frame Type"].default_value = "Stretch"
    else:
        scale.space = "RENDER_SIZE"
        scale.frame_method = "STRETCH"
    tree.links.new(src.outputs["Image"], scale.inputs["Image"])
    over = tree.nodes.new("CompositorNodeAlphaOver")
    # Up to 4.5 its inputs are Fac, Image (behind) and Image (in front): by position.
    background, foreground = (over.inputs["Background"], over.inputs["Foreground"]) if "Background" in over.inputs else (over.inputs[1], over.inputs[2])
    tree.links.new(scale.outputs["Image"], background)
    tree.links.new(layers.outputs["Image"], foreground)
    tree.links.new(over.outputs["Image"], output)


def use_overlay_compositor(scene, camera):
    """Makes `scene`'s compositor put its render over `camera`'s footage."""
    if COMPOSITOR_GROUP:
        tree = bpy.data.node_groups.new(f"wingfit over {camera.data['wingfit_camera']}", "CompositorNodeTree")
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        overlay_nodes(tree, scene, camera, tree.nodes.new("NodeGroupOutput").inputs[0])
        scene.compositing_node_group = tree
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        tree.nodes.clear()
        overlay_nodes(tree, scene, camera, tree.nodes.new("CompositorNodeComposite").inputs["Image"])
    scene.render.use_compositing = True


@contextlib.contextmanager
def overlay_scene(scene):
    """A copy of `scene` that shares its objects (and so their animation), for the overlay to set
    up as it needs; it is removed on leaving, however the block ends, with the node group made
    for it. The animator's scene is then as it was, settings and compositor alike."""
    overlay = scene.copy()
    overlay.name = f"wingfit overlay of {scene.name}"
    try:
        yield overlay
    finally:
        group = overlay.compositing_node_group if COMPOSITOR_GROUP else None
        bpy.data.scenes.remove(overlay)
        if group is not None and group.users == 0:
            bpy.data.node_groups.remove(group)


def prepare(scene, camera, engine="BLENDER_WORKBENCH", footage=True):
    """Makes `camera` the scene's, at its own resolution (at the scene's resolution percentage),
    with a transparent film composited over its footage; the view transform is Standard and there
    is no dither, so the footage keeps its values (within a grey level). For the overlay's own scene (`overlay_scene`)."""
    scene.camera = camera
    apply_camera_resolution(scene, force=True)
    scene.render.engine = engine
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    # No dither noise on the footage: 4.2's lifted the sample's dark background by 1.7 grey
    # levels on average, two thirds of its pixels by more than one.
    scene.render.dither_intensity = 0.0
    if engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light = "FLAT"
        shading.color_type = "OBJECT"
    if footage:
        use_overlay_compositor(scene, camera)
    else:
        scene.render.use_compositing = False


def render_frames(scene, camera, directory, frames, engine="BLENDER_WORKBENCH", footage=True):
    """Renders `frames` from `camera` into DIRECTORY/CAMERA_00000.png at the scene's resolution
    percentage; returns the paths. The scene itself is left untouched."""
    directory = pathlib.Path(bpy.path.abspath(str(directory)))
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    with overlay_scene(scene) as overlay:
        prepare(overlay, camera, engine, footage)
        for f in frames:
            overlay.frame_set(f)
            path = directory / f"{camera.data['wingfit_camera']}_{f:05d}.png"
            overlay.render.filepath = str(path)
            # The overlay scene as the context's, not through render's `scene` argument: that one
            # renders the context scene's frame (measured on 5.0.1: every frame came out as the
            # animator's current one).
            with bpy.context.temp_override(scene=overlay):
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
        items=[("BLENDER_WORKBENCH", "Workbench", "Fast, flat colours"), (EEVEE, "EEVEE", "Lit, slower")],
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
