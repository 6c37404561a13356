# SPDX-License-Identifier: GPL-3.0-or-later
"""The bake operator: one click, one undo step, errors in the status bar."""

import bpy

from .errors import BakeError


class SPACETIME_SKETCH_OT_bake(bpy.types.Operator):
    """Bake the chain's motion from the strokes (path following or key lines), as the camera sees it"""

    bl_idname = "spacetime_sketch.bake"
    bl_label = "Bake Lines of Action"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.mode in {'OBJECT', 'POSE', 'PAINT_GREASE_PENCIL', 'EDIT_GREASE_PENCIL'}

    def execute(self, context):
        from .bake import BakeRequest, bake
        from .rig_safety import bone_list

        s = context.scene.spacetime_sketch
        try:
            if s.stroke is None or s.armature is None:
                raise BakeError("choose a stroke (Grease Pencil object) and an armature first")
            request = BakeRequest(
                stroke=s.stroke.name, armature=s.armature.name, root=s.root_bone, tip=s.tip_bone,
                camera=s.camera.name if s.camera else "",
                frames=None if s.use_scene_range else (s.frame_start, s.frame_end), timing=s.timing,
                lines=s.lines, behavior=s.behavior, joints=s.joints, stretch=s.stretch,
                max_stretch=s.max_stretch if s.use_max_stretch else None, stretch_mode=s.bone_stretch,
                inherit_stretch=s.inherit_stretch, keys=s.keys, tolerance=s.tolerance,
                allow_bones=bone_list(s.allow_bones))
            summary = bake(context, request)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, summary.line())
        return {'FINISHED'}


class SPACETIME_SKETCH_OT_use_selected_bones(bpy.types.Operator):
    """Make the two bones selected in pose mode the body line's ends (the active one is the To bone)"""

    bl_idname = "spacetime_sketch.use_selected_bones"
    bl_label = "From Selected Bones"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.mode == 'POSE'

    def execute(self, context):
        from .selection import chain_from_selection

        try:
            armature, first, last = chain_from_selection(context)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        s = context.scene.spacetime_sketch
        s.armature = bpy.data.objects[armature]
        s.root_bone, s.tip_bone = first, last
        self.report({'INFO'}, f"body line of {armature!r}: from {first!r} to {last!r}")
        return {'FINISHED'}


classes = (SPACETIME_SKETCH_OT_bake, SPACETIME_SKETCH_OT_use_selected_bones)


register, unregister = bpy.utils.register_classes_factory(classes)
