# SPDX-License-Identifier: GPL-3.0-or-later
"""Twist cans as dials in the 3D viewport (issue 13, point 2; the paper's Fig. 11): while the active
motion's active layer is a twist layer, each of its cans at the current frame is a dial on the body
line, at its place s along the line as Blender evaluates the pose now, turning about the line's
direction there. A drag around a dial runs Turn Twist Can, which sets that can's roll (the panel's
Roll) by the angle dragged through about it on screen: one undo step per turn, Esc or a right click
puts it back. A Live motion is baked again when the turn ends, in the turn's undo step; otherwise
Bake (or Bake All) applies it.

Coordinate spaces: *_ws world; the line's points are the named bones' evaluated heads and tails.
"""

import math

import bpy
import numpy as np
from mathutils import Vector

from .errors import BakeError
from .gather import line_joints


def _active_twist(context):
    """(armature object, motion item, twist layer item) when the active object is an armature whose
    active motion's active layer is a twist layer, else None."""
    arm = context.active_object
    if arm is None or arm.type != 'ARMATURE' or arm.mode == 'EDIT':
        return None
    store = arm.spacetime_sketch
    if not 0 <= store.active_motion < len(store.motions):
        return None
    motion = store.motions[store.active_motion]
    if not 0 <= motion.active_layer < len(motion.layers):
        return None
    layer = motion.layers[motion.active_layer]
    return (arm, motion, layer) if layer.kind == 'twist' else None


def cans_at_frame(layer, frame):
    """The indices of a twist layer's cans set for `frame` (the ones a dial turns at that frame)."""
    return [k for k, can in enumerate(layer.cans) if abs(can.frame - frame) < 0.5]


def line_points_ws(arm, from_bone, to_bone, even=False):
    """The body line as the pose stands (world space): its joints as the core takes them, in line
    order ((J, 3)), and their parameters s along it ((J,)); None when it is not a body line of the rig."""
    try:
        joints, s = line_joints(arm, from_bone, to_bone, even)
    except BakeError:
        return None
    pose, m = arm.pose.bones, arm.matrix_world
    return np.array([m @ getattr(pose[bone], end) for bone, end in joints], dtype=np.float64), s


def dial_matrix(points_ws, s, at):
    """Where a can's dial stands: at the line's point at parameter `at`, its z axis along the line there."""
    k = int(np.clip(np.searchsorted(s, at, side="right") - 1, 0, len(s) - 2))
    f = (at - s[k]) / max(s[k + 1] - s[k], 1e-12)
    centre = Vector((1.0 - f) * points_ws[k] + f * points_ws[k + 1])
    along = Vector(points_ws[k + 1] - points_ws[k])
    if along.length < 1e-9:
        along = Vector((0.0, 0.0, 1.0))
    frame = along.normalized().to_track_quat('Z', 'Y').to_matrix().to_4x4()
    frame.translation = centre
    return frame


class SPACETIME_SKETCH_OT_turn_can(bpy.types.Operator):
    """Turn a twist can: drag around its dial to set its roll (Esc or right click: as it was)"""

    bl_idname = "spacetime_sketch.turn_can"
    bl_label = "Turn Twist Can"
    bl_options = {'REGISTER', 'UNDO', 'INTERNAL'}

    can: bpy.props.IntProperty(options={'SKIP_SAVE'})

    def _can(self, context):
        found = _active_twist(context)
        if found is None or not 0 <= self.can < len(found[2].cans):
            return None, None
        return found, found[2].cans[self.can]

    def _centre(self, context, found, can):
        """The can's place on screen (region pixels), or None when it is behind the view."""
        from bpy_extras import view3d_utils
        arm, motion, _ = found
        line = line_points_ws(arm, motion.from_bone, motion.to_bone, motion.joints == "even")
        if line is None:
            return None
        at = dial_matrix(*line, can.s).translation
        return view3d_utils.location_3d_to_region_2d(context.region, context.region_data, at)

    def _angle(self, event):
        return math.atan2(event.mouse_region_y - self.centre[1], event.mouse_region_x - self.centre[0])

    def invoke(self, context, event):
        found, can = self._can(context)
        if can is None or context.region is None or context.region_data is None:
            return {'CANCELLED'}
        self.centre = self._centre(context, found, can)
        if self.centre is None:
            return {'CANCELLED'}
        self.start, self.last, self.turned = can.angle, self._angle(event), 0.0
        context.window_manager.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        _, can = self._can(context)
        if can is None:
            return {'CANCELLED'}
        if event.type == 'MOUSEMOVE':
            # the angle swept about the can's place on screen, unwrapped (more than a turn is more)
            now = self._angle(event)
            self.turned += (now - self.last + math.pi) % (2.0 * math.pi) - math.pi
            self.last = now
            can.angle = self.start + self._sign(context) * self.turned
            context.area.tag_redraw()
        elif event.type == 'LEFTMOUSE' and event.value == 'RELEASE':
            arm, motion, _ = self._can(context)[0]
            if motion.live and motion.baked:  # (Live: the turn and its re-bake one undo step)
                from .live import rebake_motions
                rebake_motions(context, [(arm, motion.name)], self.report)
            return {'FINISHED'}
        elif event.type in {'RIGHTMOUSE', 'ESC'}:
            can.angle = self.start
            context.area.tag_redraw()
            return {'CANCELLED'}
        return {'RUNNING_MODAL'}

    def _sign(self, context):
        """+1 when the line there points towards the viewer (a turn counter-clockwise on screen is a
        positive roll about it), else -1."""
        found, can = self._can(context)
        arm, motion, _ = found
        line = line_points_ws(arm, motion.from_bone, motion.to_bone, motion.joints == "even")
        along = dial_matrix(*line, can.s).col[2].xyz
        towards_viewer = context.region_data.view_rotation @ Vector((0.0, 0.0, 1.0))
        return 1.0 if along.dot(towards_viewer) >= 0.0 else -1.0


class SPACETIME_SKETCH_GGT_twist_cans(bpy.types.GizmoGroup):
    bl_idname = "SPACETIME_SKETCH_GGT_twist_cans"
    bl_label = "Twist Cans"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'WINDOW'
    bl_options = {'3D', 'PERSISTENT'}

    @classmethod
    def poll(cls, context):
        found = _active_twist(context)
        return found is not None and bool(cans_at_frame(found[2], context.scene.frame_current))

    def setup(self, context):
        self.dials = []

    def refresh(self, context):
        found = _active_twist(context)
        if found is None:
            return
        arm, motion, layer = found
        cans = cans_at_frame(layer, context.scene.frame_current)
        while len(self.dials) > len(cans):
            self.gizmos.remove(self.dials.pop())
        while len(self.dials) < len(cans):
            dial = self.gizmos.new("GIZMO_GT_dial_3d")
            dial.color, dial.alpha = (0.95, 0.55, 0.2), 1.0
            dial.color_highlight, dial.alpha_highlight = (1.0, 0.8, 0.4), 1.0
            dial.line_width = 3.0
            self.dials.append(dial)
        for dial, index in zip(self.dials, cans):
            # a drag on the dial runs Turn Twist Can on its can (one undo step)
            dial.target_set_operator(SPACETIME_SKETCH_OT_turn_can.bl_idname).can = index
        self.draw_prepare(context)

    def draw_prepare(self, context):
        found = _active_twist(context)
        if found is None:
            return
        arm, motion, layer = found
        line = line_points_ws(arm, motion.from_bone, motion.to_bone, motion.joints == "even")
        if line is None:
            return
        points_ws, s = line
        for dial, index in zip(self.dials, cans_at_frame(layer, context.scene.frame_current)):
            dial.matrix_basis = dial_matrix(points_ws, s, layer.cans[index].s)


classes = (SPACETIME_SKETCH_OT_turn_can, SPACETIME_SKETCH_GGT_twist_cans)
register, unregister = bpy.utils.register_classes_factory(classes)
