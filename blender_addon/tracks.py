"""Digitising in Blender: Movie Clip Editor tracks to a DLTdv xypts file and back, so that
Blender's tracker can stand in for DLTdv.

Blender keeps a marker at `co`, normalised to the clip's size with the origin at the bottom-left
corner of the image, so that the first pixel's centre is at (0.5/W, 0.5/H). xypts pixels follow the
session's convention: the origin's corner (top-left or bottom-left) and the first pixel centre's
coordinate (0 or 1). The conversion is exact both ways for every value a clip can hold."""

import csv
import math

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper


def clip_to_pixels(co, size, origin="top-left", pixel_center=0):
    w, h = size
    u = co[0] * w - 0.5 + pixel_center
    v = (1.0 - co[1]) * h if origin == "top-left" else co[1] * h
    return u, v - 0.5 + pixel_center


def pixels_to_clip(uv, size, origin="top-left", pixel_center=0):
    w, h = size
    x = (uv[0] + 0.5 - pixel_center) / w
    y = (uv[1] + 0.5 - pixel_center) / h
    return x, (1.0 - y) if origin == "top-left" else y


def clips_to_rows(clips, first_frame=1, origin="top-left", pixel_center=0):
    """(header, rows) of an xypts table: each clip is a camera, in order; each track a point;
    row f is capture frame f, which the clip holds at frame `first_frame + f`."""
    names = sorted({t.name for c in clips for t in c.tracking.tracks})
    header = [f"{n}_cam{k + 1}_{a}" for n in names for k in range(len(clips)) for a in ("X", "Y")]
    cells = {}
    last = -1
    for k, clip in enumerate(clips):
        for t in clip.tracking.tracks:
            for m in t.markers:
                f = m.frame - first_frame
                if m.mute or f < 0:
                    continue
                cells[(t.name, k, f)] = clip_to_pixels(m.co, clip.size, origin, pixel_center)
                last = max(last, f)
    rows = []
    for f in range(last + 1):
        row = []
        for n in names:
            for k in range(len(clips)):
                uv = cells.get((n, k, f))
                row += [repr(uv[0]), repr(uv[1])] if uv else ["NaN", "NaN"]
        rows.append(row)
    return header, rows


def write_xypts(path, clips, **kw):
    header, rows = clips_to_rows(clips, **kw)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return len(header) // (2 * max(len(clips), 1)), len(rows)


def read_xypts(path):
    """{(point, camera from 1): {frame: (u, v)}} of a DLTdv xypts file (named or ptN columns)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty")
    header, body = rows[0], rows[1:]
    out = {}
    for k in range(0, len(header) - 1, 2):
        name, sep, rest = header[k].rpartition("_cam")
        if not sep or not rest.split("_")[0].isdigit():
            raise ValueError(f"{path}: column {k + 1} `{header[k]}` is not NAME_camN_X")
        cam = int(rest.split("_")[0])
        track = out.setdefault((name, cam), {})
        for f, r in enumerate(body):
            try:
                u, v = float(r[k]), float(r[k + 1])
            except (ValueError, IndexError) as e:
                raise ValueError(f"{path}: line {f + 2}, column {k + 1}: not a number") from e
            if not (math.isnan(u) or math.isnan(v)):
                track[f] = (u, v)
    return out


def tracks_from_xypts(path, clip, camera, first_frame=1, origin="top-left", pixel_center=0):
    """Adds (or replaces) the clip's tracks from one camera's columns; returns how many."""
    data = read_xypts(path)
    made = 0
    for (name, cam), samples in sorted(data.items()):
        if cam != camera or not samples:
            continue
        old = clip.tracking.tracks.get(name)
        if old is not None:
            clip.tracking.tracks.remove(old)
        t = clip.tracking.tracks.new(name=name, frame=first_frame + min(samples))
        t.markers.delete_frame(first_frame + min(samples))
        for f, uv in sorted(samples.items()):
            t.markers.insert_frame(first_frame + f, co=pixels_to_clip(uv, clip.size, origin, pixel_center))
        made += 1
    return made


_ORIGINS = [("top-left", "Top-left", "DLTdv 8, OpenCV, anipose"), ("bottom-left", "Bottom-left", "DLTdv 5-7, Argus")]


class _Convention:
    origin: bpy.props.EnumProperty(name="Origin", items=_ORIGINS, default="top-left")
    pixel_center: bpy.props.IntProperty(name="First pixel centre", min=0, max=1, default=0)
    first_frame: bpy.props.IntProperty(name="Clip frame of capture frame 0", default=1)


class WINGFIT_OT_tracks_to_xypts(bpy.types.Operator, ExportHelper, _Convention):
    """Write the Movie Clip tracks as a DLTdv xypts file: one camera per clip, one point per track"""

    bl_idname = "clip.wingfit_tracks_to_xypts"
    bl_label = "Export Tracks as xypts"
    filename_ext = ".csv"
    filter_glob: bpy.props.StringProperty(default="*.csv", options={"HIDDEN"})
    clips: bpy.props.StringProperty(name="Clips", description="Comma-separated clip names, in camera order; empty: every clip, by name", default="")

    def execute(self, context):
        names = [n.strip() for n in self.clips.split(",") if n.strip()] or sorted(c.name for c in bpy.data.movieclips)
        missing = [n for n in names if n not in bpy.data.movieclips]
        if missing or not names:
            self.report({"ERROR"}, f"wingfit: no movie clip {', '.join(missing)}" if missing else "wingfit: no movie clips")
            return {"CANCELLED"}
        clips = [bpy.data.movieclips[n] for n in names]
        points, frames = write_xypts(self.filepath, clips, first_frame=self.first_frame, origin=self.origin, pixel_center=self.pixel_center)
        self.report({"INFO"}, f"wingfit: {points} points x {len(clips)} cameras x {frames} frames to {self.filepath}")
        return {"FINISHED"}


class WINGFIT_OT_xypts_to_tracks(bpy.types.Operator, ImportHelper, _Convention):
    """Read one camera's columns of a DLTdv xypts file as Movie Clip tracks"""

    bl_idname = "clip.wingfit_xypts_to_tracks"
    bl_label = "Import xypts as Tracks"
    filename_ext = ".csv"
    filter_glob: bpy.props.StringProperty(default="*.csv", options={"HIDDEN"})
    clip: bpy.props.StringProperty(name="Clip", description="The movie clip; empty: the editor's", default="")
    camera: bpy.props.IntProperty(name="Camera", description="The camera's column in the file, from 1", default=1, min=1)

    def execute(self, context):
        clip = bpy.data.movieclips.get(self.clip) if self.clip else getattr(context.space_data, "clip", None)
        if clip is None:
            self.report({"ERROR"}, "wingfit: choose a movie clip")
            return {"CANCELLED"}
        try:
            n = tracks_from_xypts(self.filepath, clip, self.camera, self.first_frame, self.origin, self.pixel_center)
        except (OSError, ValueError) as e:
            self.report({"ERROR"}, f"wingfit: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"wingfit: {n} tracks into {clip.name}")
        return {"FINISHED"}


def menu_clip(self, context):
    self.layout.separator()
    self.layout.operator(WINGFIT_OT_tracks_to_xypts.bl_idname, text="Export tracks as xypts (wingfit)")
    self.layout.operator(WINGFIT_OT_xypts_to_tracks.bl_idname, text="Import xypts as tracks (wingfit)")


_classes = (WINGFIT_OT_tracks_to_xypts, WINGFIT_OT_xypts_to_tracks)


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.CLIP_MT_track.append(menu_clip)


def unregister():
    bpy.types.CLIP_MT_track.remove(menu_clip)
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
