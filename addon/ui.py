# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar panel in the 3D view (N panel, tab "Space-Time"): the armature's motions, the active
motion's layers and settings, and the buttons (each an operator of ops.py)."""

import bpy

from .ops import active_motion, panel_armature


def _split(layout):
    """A panel's layout with labels to the left of their fields, no animation decorators."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


class SPACETIME_SKETCH_UL_motions(bpy.types.UIList):
    """The armature's motions: name (double-click to rename) and body line."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False, icon='ARMATURE_DATA')
        sub = row.row()
        sub.alignment = 'RIGHT'
        sub.label(text=item.from_bone if item.from_bone == item.to_bone else f"{item.from_bone} → {item.to_bone}")


class SPACETIME_SKETCH_UL_layers(bpy.types.UIList):
    """A motion's stack, bottom first: mute (re-bakes), name (double-click to rename), and the base's
    Grease Pencil layer or an over-sketch layer's number of keys."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        if item.kind == 'base':
            row.label(text="", icon='CURVE_PATH')
        else:
            op = row.operator("spacetime_sketch.mute_layer", text="", emboss=False,
                              icon='HIDE_ON' if item.mute else 'HIDE_OFF')
            op.index = index
        row.prop(item, "name", text="", emboss=False)
        sub = row.row()
        sub.alignment = 'RIGHT'
        sub.active = not item.mute
        # Short, so that the name keeps the room (an over-sketch layer's strokes are shown below the list).
        if item.kind == 'oversketch':
            sub.label(text=f"{len(item.keys)} key{'s' if len(item.keys) != 1 else ''}")
        elif item.kind == 'wave':
            sub.label(text="wave", icon='FORCE_HARMONIC')
        elif item.kind == 'twist':
            sub.label(text=f"{len(item.cans)} can{'s' if len(item.cans) != 1 else ''}", icon='MOD_SCREW')
        else:
            sub.label(text=item.gp_layer)


class SPACETIME_SKETCH_UL_keys(bpy.types.UIList):
    """An over-sketch layer's keys: frame, time, relative, interval."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.label(text=f"Frame {item.frame}", icon='KEYFRAME')
        row.prop(item, "relative", text="", icon='LINKED' if item.relative else 'UNLINKED', emboss=False)
        sub = row.row()
        sub.alignment = 'RIGHT'
        sub.label(text=f"-{item.before:g}/+{item.after:g}" if item.use_interval else "to neighbours")


def _draw_camera(layout, owner, scene):
    """The Camera field: a short label (the sidebar is narrow); empty, it shows the scene's camera's
    name, greyed."""
    layout.prop(owner, "camera", text="Camera", placeholder=scene.camera.name if scene.camera is not None else "")


def _draw_stroke(layout, preview_of, what):
    """Which stroke the bake reads (layer, keyframe, points): returns the preview (None: none yet)."""
    from . import preview
    from .errors import BakeError
    try:
        shown = preview_of()
    except BakeError as exc:
        layout.label(text=str(exc), icon='ERROR')
        return None
    row = layout.row()
    row.label(text=shown.text() if shown is not None else f"{what}: no stroke drawn yet",
              icon='GREASEPENCIL' if shown is not None else 'INFO')
    return shown


def _draw_view(layout, context, shown, what):
    """Look Through Camera: a plain button, or, when the camera sees the stroke badly, a warning
    and a big button."""
    from . import ops, preview
    from .errors import BakeError
    try:
        cam = ops.bake_camera(context)
    except BakeError:
        cam = None
    warnings = preview.warnings(context.scene, cam, shown, what) if cam is not None else []
    if warnings:
        box = layout.box()
        box.alert = True
        for warning in dict.fromkeys(preview.short_warning(w) for w in warnings):
            box.label(text=warning, icon='ERROR')
        row = box.row()
        row.scale_y = 1.4
        row.operator("spacetime_sketch.look_through_camera", icon='VIEW_CAMERA')
    else:
        layout.operator("spacetime_sketch.look_through_camera", icon='VIEW_CAMERA')
    return warnings


def _draw_inherit_note(layout, arm, from_bone, to_bone, inherit_stretch):
    """Before the bake: the bones it will set to Inherit Scale: None (unless Inherit Stretch is on)."""
    from . import preview
    bones = preview.inherit_scale_none(arm, from_bone, to_bone, inherit_stretch)
    if bones:
        layout.label(text=f"Sets Inherit Scale: None on {len(bones)} bone{'s' if len(bones) != 1 else ''}",
                     icon='INFO')
    return bones


def _draw_draft(layout, context, s, arm):
    """A new motion's fields: its stroke (and which of its strokes is read), body line and camera."""
    from . import preview
    layout.prop(s, "stroke")
    shown = None
    if s.stroke is not None:
        shown = _draw_stroke(layout, lambda: preview.draft_stroke(context.scene, s.stroke), "Stroke")
    layout.prop_search(s, "from_bone", arm.data, "bones")
    layout.prop_search(s, "to_bone", arm.data, "bones")
    layout.operator("spacetime_sketch.use_selected_bones", icon='BONE_DATA')
    _draw_camera(layout, s, context.scene)
    return shown


class SPACETIME_SKETCH_PT_bake(bpy.types.Panel):
    bl_label = "Space-Time Sketch"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Space-Time"

    def draw(self, context):
        from . import preview
        layout = _split(self.layout)
        s = context.scene.spacetime_sketch
        arm = panel_armature(context)
        if context.active_object is None or context.active_object.type != 'ARMATURE':
            layout.prop(s, "armature")
        if arm is None:
            layout.label(text="Select an armature to animate", icon='INFO')
            layout.operator("spacetime_sketch.look_through_camera", icon='VIEW_CAMERA')
            return
        store = arm.spacetime_sketch
        if not len(store.motions):
            row = layout.row()
            row.scale_y = 1.4
            row.operator("spacetime_sketch.quick_start", icon='GREASEPENCIL')
        layout.label(text=f"Motions of {arm.name}")
        row = layout.row()
        row.template_list("SPACETIME_SKETCH_UL_motions", "", store, "motions", store, "active_motion", rows=2)
        col = row.column(align=True)
        col.operator("spacetime_sketch.new_motion", icon='ADD', text="")
        col.operator("spacetime_sketch.remove_motion", icon='REMOVE', text="")
        _, motion = active_motion(context)
        if motion is None or not len(store.motions):
            box = layout.box()
            box.label(text="New motion: draw a stroke, then")
            shown = _draw_draft(box, context, s, arm)
            _draw_view(layout, context, shown, f"the stroke of {s.stroke.name!r}" if s.stroke else "the stroke")
            _draw_inherit_note(layout, arm, s.from_bone, s.to_bone, False)
            row = layout.row()
            row.scale_y = 1.4
            row.operator("spacetime_sketch.bake", icon='ARMATURE_DATA', text="Bake")
            return
        layout.prop_search(motion, "from_bone", arm.data, "bones")
        layout.prop_search(motion, "to_bone", arm.data, "bones")
        layout.operator("spacetime_sketch.use_selected_bones", icon='BONE_DATA')
        _draw_camera(layout, motion, context.scene)
        shown = _draw_stroke(layout, lambda: preview.base_stroke(motion), "Base")
        if motion.baked_notice:  # (the last bake timed the stroke otherwise than asked: bursts)
            for k, line in enumerate(_wrapped(motion.baked_notice, 32)):
                layout.label(text=line, icon='INFO' if k == 0 else 'BLANK1')
        base = next((x for x in motion.layers if x.kind == 'base'), None)
        _draw_view(layout, context, shown,
                   f"the stroke of {base.stroke.name!r}" if base is not None and base.stroke else "the stroke")
        _draw_inherit_note(layout, arm, motion.from_bone, motion.to_bone, motion.inherit_stretch)
        row = layout.row(align=True)
        row.scale_y = 1.4
        row.operator("spacetime_sketch.bake", icon='ARMATURE_DATA', text="Bake")
        row.operator("spacetime_sketch.bake_all", text="Bake All")
        if motion.baked:  # (the motion's frames as last baked, beside the scene's playback range)
            first, last = motion.baked_frames
            scene = context.scene
            layout.label(text=f"Frames {first}-{last} (scene {scene.frame_start}-{scene.frame_end})", icon='TIME')
        layout.prop(motion, "live", icon='REC' if motion.live else 'PAUSE')
        layout.prop(s, "show_line", icon='OVERLAY')
        if context.mode == 'EDIT_GREASE_PENCIL':  # (the selected points of a stroke re-timed: speed_ops.py)
            row = layout.row(align=True)
            row.operator("spacetime_sketch.set_speed")
            row.operator("spacetime_sketch.even_speed")
        _draw_framing(layout, context, arm, motion)
        if motion.live and motion.live_error:
            box = layout.box()
            box.label(text="Live kept the last keys:", icon='ERROR')
            for line in _wrapped(motion.live_error, 48):
                box.label(text=line)


def _draw_framing(layout, context, arm, motion):
    """A box with Frame Body when the body line is too small to draw on through the motion's camera,
    or leaves its frame (framing.py), while the motion has no bake yet (its first stroke is drawn
    over the body)."""
    from . import framing
    from .errors import BakeError
    cam = motion.camera or context.scene.camera
    if motion.baked or cam is None or cam.type != 'CAMERA':  # (before the first stroke: what it is drawn on)
        return
    try:
        span, inside = framing.in_frame(context.scene, cam, framing.line_points_ws(arm, motion.from_bone,
                                                                                   motion.to_bone))
    except (BakeError, KeyError):
        return
    if inside and span >= framing.SMALL:
        return
    box = layout.box()
    box.label(text=f"Body small in frame ({span:.0%})" if inside else "Body partly out of frame", icon='ERROR')
    box.operator("spacetime_sketch.frame_body", icon='VIEW_CAMERA')


def _wrapped(text, width):
    """A message in lines of at most about `width` characters (the panel's labels do not wrap)."""
    import textwrap
    return textwrap.wrap(text, width) or [""]


class _MotionPanel:
    """A sub-panel of the motion's: shown when the panel's armature has an active motion."""

    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Space-Time"
    bl_parent_id = "SPACETIME_SKETCH_PT_bake"

    @classmethod
    def poll(cls, context):
        return active_motion(context)[1] is not None


class SPACETIME_SKETCH_PT_layers(_MotionPanel, bpy.types.Panel):
    bl_label = "Layers"

    def draw(self, context):
        layout = self.layout
        _, motion = active_motion(context)
        row = layout.row()
        row.template_list("SPACETIME_SKETCH_UL_layers", "", motion, "layers", motion, "active_layer", rows=3)
        col = row.column(align=True)
        col.operator("spacetime_sketch.add_layer", icon='ADD', text="")
        col.operator("spacetime_sketch.remove_layer", icon='REMOVE', text="")
        col.separator()
        col.operator("spacetime_sketch.move_layer", icon='TRIA_UP', text="").direction = "up"
        col.operator("spacetime_sketch.move_layer", icon='TRIA_DOWN', text="").direction = "down"
        layout.operator("spacetime_sketch.draw_key", icon='GREASEPENCIL',
                        text=f"Over-sketch at Frame {context.scene.frame_current}")
        row = layout.row(align=True)  # (the other refinements: each adds its layer; "Secondary" did not fit a third)
        row.operator("spacetime_sketch.add_wave_layer", icon='FORCE_HARMONIC', text="Wave")
        row.operator("spacetime_sketch.add_can", icon='MOD_SCREW', text="Twist")
        layout.operator("spacetime_sketch.add_secondary_layer", icon='BONE_DATA', text="Secondary Line")
        if not 0 <= motion.active_layer < len(motion.layers):
            return
        layer = motion.layers[motion.active_layer]
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        if layer.kind == 'twist':
            _draw_twist(layout, layer)
            return
        col.prop(layer, "stroke")
        if layer.stroke is not None:
            col.prop_search(layer, "gp_layer", layer.stroke.data, "layers")
        else:
            col.prop(layer, "gp_layer")
        if layer.kind == 'base':
            col.prop(motion, "lines")
            if motion.lines != "keys":
                col.prop(layer, "frame")
            return
        if layer.kind == 'wave':
            _draw_wave(col, layer)
            return
        if layer.kind == 'secondary':
            col.prop(layer, "sec_from")
            col.prop(layer, "sec_to")
            col.prop(layer, "sec_continues")
            own = col.column()
            own.active = not layer.sec_continues  # (a continuing line: the motion's curve, camera, no loop)
            own.prop(layer, "sec_camera")
            own.prop(layer, "sec_loop")
            own.prop(layer, "sec_follow_body")
            col.prop(layer, "sec_mirror")
            col.prop(layer, "sec_wins")
            return
        if not len(layer.keys):
            col.label(text="No keys yet: draw one (Live bakes it)" if motion.live else "No keys yet: draw one, then Bake",
                      icon='INFO')
            return
        layout.template_list("SPACETIME_SKETCH_UL_keys", "", layer, "keys", layer, "active_key", rows=2)
        if 0 <= layer.active_key < len(layer.keys):
            key = layer.keys[layer.active_key]
            col = layout.column()
            col.prop(key, "time")
            col.prop(key, "relative")
            col.prop(key, "use_interval")
            sub = col.column(align=True)
            sub.active = key.use_interval
            sub.prop(key, "before")
            sub.prop(key, "after")


class SPACETIME_SKETCH_UL_cans(bpy.types.UIList):
    """A twist layer's cans: where along the line, at which frame, how far it rolls."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.prop(item, "s", text="", emboss=False)
        row.prop(item, "frame", text="", emboss=False)
        row.prop(item, "angle", text="", emboss=False)


def _draw_twist(layout, layer):
    """A twist layer's cans (Along, Frame, Roll), with buttons to add one at the current frame and
    remove the active one; the bake re-reads them."""
    row = layout.row()
    row.template_list("SPACETIME_SKETCH_UL_cans", "", layer, "cans", layer, "active_can", rows=2)
    col = row.column(align=True)
    col.operator("spacetime_sketch.add_can", icon='ADD', text="")
    col.operator("spacetime_sketch.remove_can", icon='REMOVE', text="")
    if 0 <= layer.active_can < len(layer.cans):
        can = layer.cans[layer.active_can]
        col = layout.column()
        col.prop(can, "s")
        col.prop(can, "use_curve")
        if can.use_curve:
            col.prop(can, "u")
        sub = col.column()
        sub.active = not can.use_curve  # (a can at a point of the curve: its frame found at each bake)
        sub.prop(can, "frame")
        col.prop(can, "angle")


def _draw_wave(col, layer):
    """A wave layer's settings: how it travels (cycles or frames per cycle, which way), how much, when."""
    col.prop(layer, "travel")
    col.prop(layer, "use_frames_per_cycle")
    col.prop(layer, "frames_per_cycle" if layer.use_frames_per_cycle else "cycles")
    col.prop(layer, "amplitude")
    col.prop(layer, "use_wave_interval")
    sub = col.column(align=True)
    sub.active = layer.use_wave_interval
    sub.prop(layer, "wave_start")
    sub.prop(layer, "wave_end")
    sub.prop(layer, "ease")


class SPACETIME_SKETCH_PT_settings(_MotionPanel, bpy.types.Panel):
    """The active motion's settings, grouped: the line, its timing, the bones, the keys (the rarely
    used ones in More Settings, closed)."""

    bl_label = "Settings"

    def draw(self, context):
        layout = _split(self.layout)
        _, m = active_motion(context)
        col = layout.column()
        col.label(text="Line")
        col.prop(m, "behavior")
        col.prop(m, "joints")
        col.separator()
        col.label(text="Timing")
        col.prop(m, "timing")
        col.prop(m, "stretch")
        col.prop(m, "range_mode")
        if m.range_mode == "custom":
            sub = col.column(align=True)
            sub.prop(m, "frame_start")
            sub.prop(m, "frame_end")
        elif m.range_mode in ("auto", "drawing"):
            sub = col.column(align=True)
            sub.prop(m, "start_frame")
            sub.prop(m, "speed")
        col.separator()
        col.label(text="Bones")
        col.prop(m, "bone_stretch")
        col.prop(m, "inherit_stretch")
        col.separator()
        col.label(text="Keys")
        col.prop(m, "keys")
        if m.keys == "sparse":
            col.prop(m, "tolerance")


class SPACETIME_SKETCH_PT_more_settings(_MotionPanel, bpy.types.Panel):
    """The settings rarely changed: a clamp on the stretch, the over-sketched keys' span, the bones
    a bake may key although the rig protects them."""

    bl_label = "More Settings"
    bl_parent_id = "SPACETIME_SKETCH_PT_settings"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = _split(self.layout)
        _, m = active_motion(context)
        col = layout.column()
        row = col.row(heading="Clamp Stretch")
        row.prop(m, "use_max_stretch", text="")
        sub = row.row()
        sub.active = m.use_max_stretch
        sub.prop(m, "max_stretch", text="")
        col.prop(m, "key_span")
        col.prop(m, "loop")
        col.prop(m, "allow_bones")


class SPACETIME_SKETCH_PT_new(_MotionPanel, bpy.types.Panel):
    bl_label = "New Motion"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = _split(self.layout)
        _draw_draft(layout, context, context.scene.spacetime_sketch, panel_armature(context))
        layout.operator("spacetime_sketch.new_motion", icon='ADD', text="New Motion")


class SPACETIME_SKETCH_PT_copy(_MotionPanel, bpy.types.Panel):
    bl_label = "Copy To"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = _split(self.layout)
        s = context.scene.spacetime_sketch
        layout.prop(s, "copy_armature", text="Armature")
        if s.copy_armature is not None:
            layout.prop_search(s, "copy_from", s.copy_armature.data, "bones")
            layout.prop_search(s, "copy_to", s.copy_armature.data, "bones")
        layout.operator("spacetime_sketch.copy_motion", icon='DUPLICATE', text="Copy and Bake")


classes = (SPACETIME_SKETCH_UL_motions, SPACETIME_SKETCH_UL_layers, SPACETIME_SKETCH_UL_keys, SPACETIME_SKETCH_UL_cans, SPACETIME_SKETCH_PT_bake,
           SPACETIME_SKETCH_PT_layers, SPACETIME_SKETCH_PT_settings, SPACETIME_SKETCH_PT_more_settings,
           SPACETIME_SKETCH_PT_new, SPACETIME_SKETCH_PT_copy)


register, unregister = bpy.utils.register_classes_factory(classes)
