"""wingfit for Blender: import a wing capture session (the wingfit binary fits it), get the rig,
cameras and footage, render the overlay, export glTF clips (in slow motion too), retarget the take
onto an armature of one's own, and digitise with Movie Clip tracks.
The add-on runs the binary for every computation; it fits nothing itself."""

from . import capture_import, clip_export, compositing, preferences, retarget, tracks

_modules = (preferences, capture_import, compositing, clip_export, retarget, tracks)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
