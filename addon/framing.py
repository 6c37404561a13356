# SPDX-License-Identifier: GPL-3.0-or-later
"""The body big enough to draw on (issue 20, point 5): how much of the camera's frame a body line
spans, and the camera moved to frame it.

Quick Start checks the body line through the camera it uses: when the line spans less than a fifth
of the frame (its larger side), or leaves the frame, it says so, and Frame Body (the panel, or
bpy.ops.spacetime_sketch.frame_body()) moves the camera so that the line fills about half of the
frame, centred: a perspective camera slides in its own view plane and along its axis, an
orthographic one slides and changes its scale. One undo step.

Coordinate spaces: *_ws world; *_cs camera space (the camera looks down -z); frame coordinates are
Blender's world_to_camera_view ones (0..1 across the frame's width and height, depth in z).
"""

import bpy
import numpy as np
from mathutils import Vector

from .errors import BakeError

SMALL = 0.2    # below this share of the frame the body line is too small to draw on
FILL = 0.5     # the share Frame Body makes it span


def line_points_ws(arm, first, last):
    """The body line from bone `first` to bone `last` as it is posed now, world space (its bones'
    heads, the last one's tail and the first one's)."""
    from .chain import resolve_body_line
    parents = {b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}
    names, _ = resolve_body_line(parents, first, last, repr(arm.name))
    pose = arm.pose.bones  # (head and tail: armature space, as the pose stands)
    points_as = [pose[n].head for n in names] + [pose[names[-1]].tail, pose[names[0]].tail]
    return np.array([tuple(arm.matrix_world @ p) for p in points_as])


def in_frame(scene, cam, points_ws):
    """(span, inside): the share of the camera's frame the points span (the larger of their extent
    across its width and its height), and whether all of them are in the frame, in front of it."""
    from bpy_extras.object_utils import world_to_camera_view
    frame = np.array([tuple(world_to_camera_view(scene, cam, Vector(p))) for p in points_ws])
    inside = bool(((frame[:, :2] >= 0.0) & (frame[:, :2] <= 1.0)).all() and (frame[:, 2] > 0.0).all())
    span = float(np.ptp(frame[:, :2], axis=0).max()) if (frame[:, 2] > 0.0).all() else 0.0
    return span, inside


def advice(scene, cam, points_ws):
    """Quick Start's phrase when the body line is too small to draw on or leaves the frame, else None."""
    span, inside = in_frame(scene, cam, points_ws)
    if inside and span >= SMALL:
        return None
    where = (f"spans {span:.0%} of camera {cam.name!r}'s frame" if inside
             else f"is not all inside camera {cam.name!r}'s frame")
    return f"the body line {where}: press Frame Body in the panel to frame it"


def frame_body(scene, cam, points_ws):
    """Moves camera object `cam` so that the points fill FILL of its frame, centred: slid in its own
    view plane and, perspective, along its axis; orthographic, its scale changed. Returns the span
    reached."""
    points_ws = np.asarray(points_ws, float)
    for _ in range(3):  # (a perspective camera: each step brings it closer, as the depths change)
        world_from_camera = np.array(cam.matrix_world)
        axes = world_from_camera[:3, :3] / np.linalg.norm(world_from_camera[:3, :3], axis=0)
        points_cs = (points_ws - world_from_camera[:3, 3]) @ axes
        depth = -points_cs[:, 2]
        if cam.data.type == 'ORTHO':
            middle = 0.5 * (points_cs[:, :2].min(axis=0) + points_cs[:, :2].max(axis=0))
            shift_cs = np.array([middle[0], middle[1], 0.0])
        else:
            if (depth <= cam.data.clip_start).any():
                # behind or at the camera: first back it off along its axis to see them all
                shift_cs = np.array([0.0, 0.0, depth.min() - cam.data.clip_start - np.ptp(points_cs, axis=0).max() * 2.0])
            else:
                seen = points_cs[:, :2] / depth[:, None]  # (the view plane at depth 1)
                middle = 0.5 * (seen.min(axis=0) + seen.max(axis=0))
                centre_depth = float(np.median(depth))
                shift_cs = np.array([middle[0] * centre_depth, middle[1] * centre_depth, 0.0])
        cam.matrix_world = _moved(cam.matrix_world, axes @ shift_cs)
        bpy.context.view_layer.update()
        span, inside = in_frame(scene, cam, points_ws)
        if span <= 0.0:
            continue
        if cam.data.type == 'ORTHO':
            cam.data.ortho_scale *= span / FILL
        else:
            world_from_camera = np.array(cam.matrix_world)
            axes = world_from_camera[:3, :3] / np.linalg.norm(world_from_camera[:3, :3], axis=0)
            points_cs = (points_ws - world_from_camera[:3, 3]) @ axes
            centre_depth = float(np.median(-points_cs[:, 2]))
            # (a size on screen goes as 1 / depth: the depth that makes the span FILL)
            along = centre_depth * (1.0 - span / FILL)
            cam.matrix_world = _moved(cam.matrix_world, axes @ np.array([0.0, 0.0, -along]))
            cam.data.clip_start = min(cam.data.clip_start, 0.05 * centre_depth * span / FILL)
        bpy.context.view_layer.update()
        span, inside = in_frame(scene, cam, points_ws)
        if inside and abs(span - FILL) < 0.02:
            break
    return in_frame(scene, cam, points_ws)[0]


def _moved(matrix, by_ws):
    out = matrix.copy()
    out.translation = out.translation + Vector(tuple(by_ws))
    return out


def motion_line(context):
    """(armature, camera object, body line points world) of the panel's active motion."""
    from .ops import active_motion
    arm, item = active_motion(context)
    if item is None:
        raise BakeError("make a motion first (Quick Start)")
    cam = item.camera or context.scene.camera
    if cam is None or cam.type != 'CAMERA':
        raise BakeError(f"motion {item.name!r} has no camera to frame its body in")
    return arm, cam, line_points_ws(arm, item.from_bone, item.to_bone)


class SPACETIME_SKETCH_OT_frame_body(bpy.types.Operator):
    """Move the active motion's camera so that its body line fills about half of the frame, centred (a \
perspective camera slides and moves along its axis, an orthographic one slides and changes its scale)"""

    bl_idname = "spacetime_sketch.frame_body"
    bl_label = "Frame Body"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        try:
            arm, cam, points_ws = motion_line(context)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        span = frame_body(context.scene, cam, points_ws)
        self.report({'INFO'}, f"moved camera {cam.name!r}: the body line spans {span:.0%} of its frame")
        return {'FINISHED'}


def register():
    bpy.utils.register_class(SPACETIME_SKETCH_OT_frame_body)


def unregister():
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_frame_body)
