# SPDX-License-Identifier: GPL-3.0-or-later
"""The panel's settings, stored on the scene (saved with the file)."""

import bpy


def _is_gp(_self, obj):
    return obj.type == 'GREASEPENCIL'


def _is_armature(_self, obj):
    return obj.type == 'ARMATURE'


def _is_camera(_self, obj):
    return obj.type == 'CAMERA'


class SpacetimeSketchSettings(bpy.types.PropertyGroup):
    stroke: bpy.props.PointerProperty(name="Stroke", type=bpy.types.Object, poll=_is_gp,
                                      description="Grease Pencil object: its active layer's last stroke is used")
    armature: bpy.props.PointerProperty(name="Armature", type=bpy.types.Object, poll=_is_armature,
                                        description="The armature to animate")
    root_bone: bpy.props.StringProperty(name="From", description="The bone at the body line's start")
    tip_bone: bpy.props.StringProperty(
        name="To", description="The bone at the body line's end: below the first, above it, or anywhere in the "
                               "tree (the line then runs through their common ancestor); the same bone for one segment")
    camera: bpy.props.PointerProperty(name="Camera", type=bpy.types.Object, poll=_is_camera,
                                      description="The camera the stroke is seen through (empty: the scene's camera)")
    use_scene_range: bpy.props.BoolProperty(name="Scene Range", default=True,
                                            description="Bake over the scene's frame range")
    frame_start: bpy.props.IntProperty(name="Start", default=1)
    frame_end: bpy.props.IntProperty(name="End", default=100)
    lines: bpy.props.EnumProperty(
        name="Lines",
        items=[("auto", "Automatic", "Key lines when the active layer has strokes on two or more keyframes, "
                                     "else one space-time curve"),
               ("curve", "Space-Time Curve", "The last stroke is a path drawn in time: path following"),
               ("keys", "Key Lines", "One line of action per keyframe of the active layer, interpolated")],
        default="auto")
    behavior: bpy.props.EnumProperty(
        name="Behavior",
        items=[("auto", "Automatic", "From the stroke's geometry, part by part: cusps bounce, loops roll, "
                                     "the rest follows the path"),
               ("path", "Path Following", "The body follows the stroke"),
               ("bounce", "Bounce", "Every cusp of the stroke is a contact"),
               ("roll", "Roll", "Every loop of the stroke is a roll")],
        default="auto")
    joints: bpy.props.EnumProperty(
        name="Joints",
        items=[("length", "By Length", "Joints along the line by the bones' rest lengths"),
               ("even", "Evenly", "Joints evenly along the line, whatever the bones' lengths")],
        default="length")
    bone_stretch: bpy.props.EnumProperty(
        name="Bones",
        items=[("stretch", "Stretch", "Bones stretch along their axis to follow the line's length (the paper)"),
               ("volume", "Keep Volume", "As Stretch, the other two axes scaled by 1/sqrt(stretch)"),
               ("rigid", "Rigid", "Bone lengths kept; they turn in depth to reach the line (loose where out of reach)")],
        default="stretch")
    inherit_stretch: bpy.props.BoolProperty(
        name="Inherit Stretch", default=False,
        description="Children inherit their parent's stretch as the rig's Inherit Scale says; off: the line's "
                    "child bones are set to Inherit Scale None (reported)")
    allow_bones: bpy.props.StringProperty(
        name="Allow Bones",
        description="Bones of the line to key even though the rig moves them itself (constraints, IK chains, "
                    "drivers, Rigify MCH-/ORG-/DEF- bones, hidden bone collections), separated by commas; "
                    "empty: such bones are refused")
    keys: bpy.props.EnumProperty(
        name="Keys",
        items=[("dense", "Every Frame", "A key on every frame: exact"),
               ("sparse", "Sparse Bezier", "Bezier keys editable in the Graph Editor: one at least every 16 frames, "
                                           "more where needed to keep every joint within the tolerance on screen")],
        default="dense")
    tolerance: bpy.props.FloatProperty(
        name="Tolerance", default=0.002, min=1e-6, soft_max=0.05, precision=4,
        description="Sparse keys: how far a joint may drift on screen from the exact solution, as a fraction of "
                    "the body line's length")
    stretch: bpy.props.FloatProperty(
        name="Stretch", default=1.0, min=0.0, soft_max=3.0,
        description="Squash and stretch from drawing speed: 1 as drawn, 0 rigid, above 1 exaggerated")
    use_max_stretch: bpy.props.BoolProperty(name="Clamp Stretch", default=False,
                                            description="Limit each bone's stretch")
    max_stretch: bpy.props.FloatProperty(name="Max Stretch", default=2.0, min=1.0, soft_max=10.0,
                                         description="Stretch ratios are kept within [1/this, this]")
    timing: bpy.props.EnumProperty(
        name="Timing",
        items=[("pen", "Pen", "The pen's recorded timing when usable, else the sample index"),
               ("index", "Sample Index", "One step per sample, as the paper"),
               ("arc", "Arc Length", "Uniform speed along the stroke: the body keeps its length")],
        default="pen")


classes = (SpacetimeSketchSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.spacetime_sketch = bpy.props.PointerProperty(type=SpacetimeSketchSettings)


def unregister():
    del bpy.types.Scene.spacetime_sketch
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
