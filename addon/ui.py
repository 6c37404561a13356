# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar panel in the 3D view (N panel, tab "Space-Time"): the armature's motions, the active
motion's layers and settings, and the buttons (each an operator of ops.py)."""

import bpy

from .ops import active_motion, panel_armature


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
        sub.label(text=f"{len(item.keys)} key{'s' if len(item.keys) != 1 else ''}" if item.kind == 'oversketch'
                  else item.gp_layer)


class SPACETIME_SKETCH_UL_keys(bpy.types.UIList):
    """An over-sketch layer's keys: frame, time, relative, interval."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.label(text=f"Frame {item.frame}", icon='KEYFRAME')
        row.prop(item, "relative", text="", icon='LINKED' if item.relative else 'UNLINKED', emboss=False)
        sub = row.row()
        sub.alignment = 'RIGHT'
        sub.label(text=f"-{item.before:g}/+{item.after:g}" if item.use_interval else "to neighbours")


def _draw_draft(layout, s, arm):
    """A new motion's fields: its stroke, body line and camera."""
    layout.prop(s, "stroke")
    layout.prop_search(s, "from_bone", arm.data, "bones")
    layout.prop_search(s, "to_bone", arm.data, "bones")
    layout.operator("spacetime_sketch.use_selected_bones", icon='BONE_DATA')
    layout.prop(s, "camera", text="Camera" if s.camera else "Camera (scene's)")


class SPACETIME_SKETCH_PT_bake(bpy.types.Panel):
    bl_label = "Space-Time Sketch"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Space-Time"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.spacetime_sketch
        arm = panel_armature(context)
        if context.active_object is None or context.active_object.type != 'ARMATURE':
            layout.prop(s, "armature")
        if arm is None:
            layout.label(text="Select an armature to animate", icon='INFO')
            return
        store = arm.spacetime_sketch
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
            _draw_draft(box, s, arm)
            layout.operator("spacetime_sketch.bake", icon='ARMATURE_DATA', text="Bake")
            return
        layout.prop_search(motion, "from_bone", arm.data, "bones")
        layout.prop_search(motion, "to_bone", arm.data, "bones")
        layout.operator("spacetime_sketch.use_selected_bones", icon='BONE_DATA')
        layout.prop(motion, "camera", text="Camera" if motion.camera else "Camera (scene's)")
        row = layout.row(align=True)
        row.scale_y = 1.4
        row.operator("spacetime_sketch.bake", icon='ARMATURE_DATA', text="Bake")
        row.operator("spacetime_sketch.bake_all", text="Bake All")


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
        if not 0 <= motion.active_layer < len(motion.layers):
            return
        layer = motion.layers[motion.active_layer]
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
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
        if not len(layer.keys):
            col.label(text="No keys yet: draw one, then Bake", icon='INFO')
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


class SPACETIME_SKETCH_PT_settings(_MotionPanel, bpy.types.Panel):
    bl_label = "Settings"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        _, m = active_motion(context)
        col = layout.column()
        col.prop(m, "behavior")
        col.prop(m, "timing")
        col.prop(m, "stretch")
        row = col.row(heading="Clamp Stretch")
        row.prop(m, "use_max_stretch", text="")
        sub = row.row()
        sub.active = m.use_max_stretch
        sub.prop(m, "max_stretch", text="")
        col.prop(m, "joints")
        col.prop(m, "bone_stretch")
        col.prop(m, "inherit_stretch")
        col.prop(m, "keys")
        if m.keys == "sparse":
            col.prop(m, "tolerance")
        col.prop(m, "key_span")
        col.prop(m, "allow_bones")
        col.prop(m, "range_mode")
        if m.range_mode == "custom":
            row = col.row(align=True)
            row.prop(m, "frame_start")
            row.prop(m, "frame_end")
        elif m.range_mode in ("auto", "drawing"):
            col.prop(m, "start_frame")
            col.prop(m, "speed")


class SPACETIME_SKETCH_PT_new(_MotionPanel, bpy.types.Panel):
    bl_label = "New Motion"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        _draw_draft(layout, context.scene.spacetime_sketch, panel_armature(context))
        layout.operator("spacetime_sketch.new_motion", icon='ADD', text="New Motion")


class SPACETIME_SKETCH_PT_copy(_MotionPanel, bpy.types.Panel):
    bl_label = "Copy To"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.spacetime_sketch
        layout.prop(s, "copy_armature", text="Armature")
        if s.copy_armature is not None:
            layout.prop_search(s, "copy_from", s.copy_armature.data, "bones")
            layout.prop_search(s, "copy_to", s.copy_armature.data, "bones")
        layout.operator("spacetime_sketch.copy_motion", icon='DUPLICATE', text="Copy and Bake")


classes = (SPACETIME_SKETCH_UL_motions, SPACETIME_SKETCH_UL_layers, SPACETIME_SKETCH_UL_keys, SPACETIME_SKETCH_PT_bake,
           SPACETIME_SKETCH_PT_layers, SPACETIME_SKETCH_PT_settings, SPACETIME_SKETCH_PT_new, SPACETIME_SKETCH_PT_copy)


register, unregister = bpy.utils.register_classes_factory(classes)
