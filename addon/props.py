# SPDX-License-Identifier: GPL-3.0-or-later
"""The panel's scene-level fields (saved with the file): which armature the panel shows when the
active object is not one, and the draft of a new motion (its stroke, body line and camera) and of
a copy. A motion's own settings live on the motion (store.py), never here."""

import bpy


def _is_gp(_self, obj):
    return obj.type == 'GREASEPENCIL'


def _is_armature(_self, obj):
    return obj.type == 'ARMATURE'


def _is_camera(_self, obj):
    return obj.type == 'CAMERA'


def _sync_overlay():
    from . import overlay
    overlay.sync()


class SpacetimeSketchSettings(bpy.types.PropertyGroup):
    armature: bpy.props.PointerProperty(
        name="Armature", type=bpy.types.Object, poll=_is_armature,
        description="The armature whose motions the panel shows when the active object is not an armature")
    stroke: bpy.props.PointerProperty(
        name="Stroke", type=bpy.types.Object, poll=_is_gp,
        description="A new motion's base: the last stroke of this Grease Pencil object's active layer (the drawing "
                    "shown at the current frame), or its key lines")
    from_bone: bpy.props.StringProperty(name="From", description="A new motion's body line: the bone at its start")
    to_bone: bpy.props.StringProperty(
        name="To", description="A new motion's body line: the bone at its end (below the first, above it, or anywhere "
                               "in the tree: the line then runs through their common ancestor; the same bone for one "
                               "segment)")
    camera: bpy.props.PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera,
                                      description="A new motion's camera (empty: the scene's camera)")
    copy_armature: bpy.props.PointerProperty(name="Copy To", type=bpy.types.Object, poll=_is_armature,
                                             description="The armature to copy the active motion to")
    copy_from: bpy.props.StringProperty(name="From", description="The copy's body line: the bone at its start")
    copy_to: bpy.props.StringProperty(name="To", description="The copy's body line: the bone at its end")
    show_line: bpy.props.BoolProperty(
        name="Show Line", default=True, update=lambda self, context: _sync_overlay(),
        description="Draw baked motions' line of action at the current frame in the 3D view, with the path of "
                    "its centre (a tick per frame, coloured by behaviour), contacts and over-sketched keys")


classes = (SpacetimeSketchSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.spacetime_sketch = bpy.props.PointerProperty(type=SpacetimeSketchSettings)


def unregister():
    del bpy.types.Scene.spacetime_sketch
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
