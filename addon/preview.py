# SPDX-License-Identifier: GPL-3.0-or-later
"""What the panel tells before a bake, read from the scene as it is now (reads only, cheap enough for
a panel's draw): which stroke a bake will read (Grease Pencil layer, keyframe, points), what is
wrong with it as the camera sees it (gather.view_warnings, at the current frame), which camera that
is, and which bones the bake will set to Inherit Scale: None."""

from dataclasses import dataclass, field

import numpy as np

from . import compat
from .chain import resolve_body_line
from .errors import BakeError


@dataclass
class StrokePreview:
    layer: str                  # the Grease Pencil layer
    frames: list                # the keyframe of the curve, or of each key line
    points: int                 # how many points the bake reads
    key_lines: bool             # key lines (one per keyframe) rather than one curve
    lines_ws: list = field(default_factory=list)  # the points (N x 3, world space) of each stroke read

    def text(self):
        """One short line for the sidebar: "Lines, frame 1: 73 points"."""
        if self.key_lines:
            return f"{self.layer}: {len(self.frames)} key lines, {self.points} points"
        return f"{self.layer}, frame {self.frames[0]}: {self.points} points"


def _lines(gp, gp_layer, frame, lines):
    """The strokes a base on this layer reads: key lines when `lines` says so (or "auto" and the
    layer has strokes on two or more keyframes), else the last stroke of the keyframe at `frame`."""
    stroke_frames = compat.stroke_frames(gp, gp_layer)
    if lines == "keys" or (lines == "auto" and len(stroke_frames) >= 2):
        keys = compat.read_key_lines(gp, gp_layer)
        return StrokePreview(gp_layer.name, [f for f, _ in keys], sum(len(p) for _, p in keys), True,
                             [p for _, p in keys])
    stroke = compat.read_keyframe_stroke(gp, gp_layer, frame)
    if stroke is None and len(stroke_frames) == 1:  # its one keyframe slid in the Dope Sheet: the bake follows it
        frame = stroke_frames[0]
        stroke = compat.read_keyframe_stroke(gp, gp_layer, frame)
    if stroke is None:
        return None
    return StrokePreview(gp_layer.name, [frame], len(stroke[0]), False, [stroke[0]])


def draft_stroke(scene, gp):
    """The stroke a new motion's first Bake reads from Grease Pencil object `gp`: the last stroke of
    its active layer in the drawing shown at the current frame (or that layer's key lines). None
    when there is none yet; BakeError when the layer cannot be used (hidden, locked)."""
    try:
        layer_name, frame = compat.active_layer(gp, scene.frame_current)
    except BakeError:
        if not len(gp.data.layers) or not any(len(x.frames) for x in gp.data.layers):
            return None  # nothing drawn yet
        raise
    return _lines(gp, compat.find_layer(gp, layer_name), frame, "auto")


def base_stroke(item):
    """The stroke the stored motion `item` (the panel's property group) bakes from: its base layer's.
    None when its Grease Pencil object, layer or keyframe is gone (the bake says which)."""
    base = next((x for x in item.layers if x.kind == 'base'), None)
    if base is None or base.stroke is None or base.stroke.type != 'GREASEPENCIL':
        return None
    gp_layer = compat.find_layer(base.stroke, base.gp_layer)
    if gp_layer is None:
        return None
    return _lines(base.stroke, gp_layer, base.frame, item.lines)


def camera(scene, chosen):
    """The camera a bake sees through: the chosen one, else the scene's (None when there is none)."""
    cam = chosen if chosen is not None else scene.camera
    return cam if cam is not None and cam.type == 'CAMERA' else None


def warnings(scene, cam, preview, what):
    """gather.view_warnings for the previewed strokes, through the camera where it is now."""
    from .gather import view_warnings
    if cam is None or preview is None or cam.data.type not in {'PERSP', 'ORTHO'}:
        return []
    world_from_camera = np.array(cam.matrix_world.normalized(), dtype=np.float64)[None]
    out = []
    for points in preview.lines_ws:
        out += view_warnings(scene, cam, world_from_camera, points, what, [scene.frame_current])
    return out


def short_warning(warning):
    """A view warning in a few words, for the sidebar."""
    if "foreshortened" in warning:
        return "Camera sees it foreshortened"
    if "outside" in warning:
        return "Leaves the camera's frame"
    return warning


def inherit_scale_none(arm, from_bone, to_bone, inherit_stretch):
    """The bones of the body line a bake sets to Inherit Scale: None (its child bones, every one but
    the common ancestor, not already None), unless Inherit Stretch is on. [] when the line is not
    set up yet."""
    if inherit_stretch or arm is None or not from_bone or not to_bone:
        return []
    bones = arm.data.bones
    try:
        names, common = resolve_body_line({b.name: (b.parent.name if b.parent else None) for b in bones},
                                          from_bone, to_bone)
    except BakeError:
        return []
    return [n for k, n in enumerate(names) if k != common and bones[n].inherit_scale != 'NONE']
