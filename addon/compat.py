# SPDX-License-Identifier: GPL-3.0-or-later
"""The one place where Blender versions differ (4.3 to 5.2): Grease Pencil v3 data and the
action/F-curve containers. Everything above this module sees plain numpy arrays.

4.3: bpy.data.grease_pencils_v3, Action.fcurves (no slots).
4.4+: slotted actions (Action.slots, layers, strips, channelbags); 5.0 removed Action.fcurves.
"""

import bpy
import numpy as np

from .errors import BakeError

VERSION = bpy.app.version
SLOTTED = VERSION >= (4, 4, 0)


# --- Grease Pencil ------------------------------------------------------------------------------

def _get(collection, prop, count, width=1, dtype=np.float32):
    buf = np.empty(count * width, dtype)
    collection.foreach_get(prop, buf)
    return buf.reshape(count, width) if width > 1 else buf


def layer_to_world(obj, layer):
    """World-from-layer matrix (a mathutils Matrix) of a Grease Pencil v3 layer."""
    if layer.parent is None:
        return obj.matrix_world @ layer.matrix_local
    parent_ws = layer.parent.matrix_world
    if layer.parent.type == 'ARMATURE' and layer.parent_bone:
        bone = layer.parent.pose.bones.get(layer.parent_bone)
        if bone is not None:
            parent_ws = parent_ws @ bone.matrix
    return parent_ws @ layer.matrix_parent_inverse @ layer.matrix_local


def _active_layer(obj):
    if obj.type != 'GREASEPENCIL':
        raise BakeError(f"object {obj.name!r} is not a Grease Pencil object (it is a {obj.type.lower()})")
    layers = obj.data.layers
    layer = layers.active if layers.active is not None else (layers[0] if len(layers) else None)
    if layer is None:
        raise BakeError(f"Grease Pencil object {obj.name!r} has no layer")
    return layer


def _last_stroke(obj, layer, gp_frame):
    """(points_ws N x 3 float64, delta_time N float64 or None) of the drawing's last stroke, or None."""
    drawing = gp_frame.drawing if gp_frame is not None else None
    if drawing is None or getattr(drawing, "type", 'DRAWING') != 'DRAWING':
        return None
    offsets = _get(drawing.curve_offsets, "value", len(drawing.curve_offsets), dtype=np.int32)
    if len(offsets) < 2:
        return None
    first, last = int(offsets[-2]), int(offsets[-1])
    attributes = drawing.attributes
    position = attributes["position"]
    total = len(position.data)
    points_ls = _get(position.data, "vector", total, 3)[first:last].astype(np.float64)
    delta_time = None
    timing = attributes.get("delta_time")
    if timing is not None and timing.domain == 'POINT' and timing.data_type == 'FLOAT':
        delta_time = _get(timing.data, "value", total)[first:last].astype(np.float64)
    matrix = np.array(layer_to_world(obj, layer), dtype=np.float64)
    return points_ls @ matrix[:3, :3].T + matrix[:3, 3], delta_time


def read_stroke(obj, frame):
    """The stroke a bake uses: the last stroke of the active layer's drawing shown at `frame`.

    Returns (points_ws: N x 3 float64, delta_time: N float64 or None, where: str).
    """
    layer = _active_layer(obj)
    gp_frame = layer.get_frame_at(frame)
    if gp_frame is None:
        gp_frame = next((f for f in layer.frames if f.drawing is not None), None)
    stroke = _last_stroke(obj, layer, gp_frame)
    if stroke is None:
        where = f"frame {gp_frame.frame_number}" if gp_frame is not None else "any frame"
        raise BakeError(f"layer {layer.name!r} of {obj.name!r} has no stroke at {where}")
    return stroke[0], stroke[1], f"layer {layer.name!r}, frame {gp_frame.frame_number}"


def read_key_lines(obj):
    """The last stroke of every keyframe of the active layer that has one, in frame order.

    Returns [(frame_number, points_ws N x 3 float64)], possibly with a single entry.
    """
    layer = _active_layer(obj)
    keys = []
    for gp_frame in sorted(layer.frames, key=lambda f: f.frame_number):
        stroke = _last_stroke(obj, layer, gp_frame)
        if stroke is not None:
            keys.append((gp_frame.frame_number, stroke[0]))
    return keys, layer.name


# --- Actions and F-curves -------------------------------------------------------------------------

def ensure_action(obj, name):
    """The object's active action (a new one named `name` if it has none) and, 4.4+, its slot.

    Respects NLA tweak mode: there the tweaked strip's action is the active one.
    """
    anim = obj.animation_data or obj.animation_data_create()
    action = anim.action
    if action is None:
        action = bpy.data.actions.new(name)
        anim.action = action
    slot = None
    if SLOTTED:
        slot = anim.action_slot
        if slot is None:
            slot = next((s for s in action.slots if s.target_id_type in {'OBJECT', 'UNSPECIFIED'}), None)
            if slot is None:
                slot = action.slots.new(id_type='OBJECT', name=obj.name)
            anim.action_slot = slot
    return action, slot


class Channels:
    """The F-curves of one action (and slot): find, create in a group, in bulk."""

    def __init__(self, action, slot):
        if SLOTTED:
            layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
            strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type='KEYFRAME')
            bag = strip.channelbag(slot, ensure=True)
            self._fcurves, self._groups = bag.fcurves, bag.groups
        else:
            self._fcurves, self._groups = action.fcurves, action.groups
        self._index = {(fc.data_path, fc.array_index): fc for fc in self._fcurves}

    def get(self, path, index):
        return self._index.get((path, index))

    def ensure(self, path, index, group_name):
        fc = self._index.get((path, index))
        if fc is None:
            fc = self._fcurves.new(path, index=index)
            group = self._groups.get(group_name) or self._groups.new(group_name)
            fc.group = group
            self._index[(path, index)] = fc
        return fc

    def all(self):
        return list(self._fcurves)
