# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar panel in the 3D view (N panel, tab "Space-Time")."""

import bpy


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
        layout.prop(s, "stroke")
        layout.prop(s, "armature")
        if s.armature is not None:
            layout.prop_search(s, "root_bone", s.armature.data, "bones")
            layout.prop_search(s, "tip_bone", s.armature.data, "bones")
        else:
            layout.prop(s, "root_bone")
            layout.prop(s, "tip_bone")
        layout.operator("spacetime_sketch.use_selected_bones", icon='BONE_DATA')
        layout.prop(s, "camera", text="Camera" if s.camera else "Camera (scene's)")
        layout.prop(s, "lines")
        layout.prop(s, "behavior")
        layout.prop(s, "joints")
        layout.prop(s, "timing")
        layout.prop(s, "bone_stretch")
        layout.prop(s, "inherit_stretch")
        layout.prop(s, "allow_bones")
        layout.prop(s, "keys")
        if s.keys == "sparse":
            layout.prop(s, "tolerance")
        layout.prop(s, "stretch")
        row = layout.row(heading="Clamp Stretch")
        row.prop(s, "use_max_stretch", text="")
        sub = row.row()
        sub.active = s.use_max_stretch
        sub.prop(s, "max_stretch", text="")
        layout.prop(s, "use_scene_range")
        if not s.use_scene_range:
            row = layout.row(align=True)
            row.prop(s, "frame_start")
            row.prop(s, "frame_end")
        layout.operator("spacetime_sketch.bake", icon='ARMATURE_DATA', text="Bake")


classes = (SPACETIME_SKETCH_PT_bake,)


register, unregister = bpy.utils.register_classes_factory(classes)
