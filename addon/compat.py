# SPDX-License-Identifier: GPL-3.0-or-later
"""The one place where Blender versions differ (4.3 to 5.2): Grease Pencil v3 data and the
action/F-curve containers. Everything above this module sees plain numpy arrays.

4.3: bpy.data.grease_pencils_v3, Action.fcurves (no slots).
4.4+: slotted actions (Action.slots, layers, strips, channelbags); 5.0 removed Action.fcurves.
"""

import bpy
import numpy as np

from . import nla
from .errors import BakeError

VERSION = bpy.app.version
SLOTTED = VERSION >= (4, 4, 0)


# --- Grease Pencil ------------------------------------------------------------------------------

def BRUSH_TOGGLE(value):  # noqa: N802 (a keymap item's properties, named like the keymap's)
    """The brush stroke operator's property that makes its stroke erase or smooth (Ctrl and Shift
    in Blender's keymap): {"mode": value} in 4.3, {"brush_toggle": value} later."""
    names = bpy.ops.grease_pencil.brush_stroke.get_rna_type().properties.keys()
    return {"brush_toggle" if "brush_toggle" in names else "mode": value}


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
    """The layer a bake reads: the active one (else the first); it must be shown and unlocked."""
    if obj.type != 'GREASEPENCIL':
        raise BakeError(f"object {obj.name!r} is not a Grease Pencil object (it is a {obj.type.lower()})")
    layers = obj.data.layers
    layer = layers.active if layers.active is not None else (layers[0] if len(layers) else None)
    if layer is None:
        raise BakeError(f"Grease Pencil object {obj.name!r} has no layer")
    _check_usable(obj, layer)
    return layer


def _check_usable(obj, layer):
    """A hidden or locked layer (or one in a hidden or locked group) is not baked from: what the
    user cannot see or has protected is not what they mean to animate."""
    for state, verb in (("hide", "hidden"), ("lock", "locked")):
        if getattr(layer, state):
            raise BakeError(f"layer {layer.name!r} of {obj.name!r} is {verb}: "
                            f"{'show' if state == 'hide' else 'unlock'} it, or make another layer active")
        group = layer.parent_group
        while group is not None:
            if getattr(group, state):
                raise BakeError(f"layer {layer.name!r} of {obj.name!r} is in the {verb} layer group "
                                f"{group.name!r}: {'show' if state == 'hide' else 'unlock'} the group, "
                                "or make another layer active")
            group = group.parent_group


def _last_stroke(obj, layer, gp_frame):
    """(points_ws N x 3 float64, delta_time N float64 or None) of the drawing's last stroke, or None."""
    drawing = gp_frame.drawing if gp_frame is not None else None
    if drawing is None or getattr(drawing, "type", 'DRAWING') != 'DRAWING':
        return None
    if len(drawing.curve_offsets) < 2:  # no stroke (an empty drawing's one offset reads as none)
        return None
    offsets = _get(drawing.curve_offsets, "value", len(drawing.curve_offsets), dtype=np.int32)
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


def drawing_points(drawing):
    """A drawing's points in bulk: (positions N x 3 float64 in layer space, stroke offsets (S + 1
    int32), selected N bool (a stroke selected as a whole selects its points), delta_time N
    float64 or None when the drawing has no pen timing)."""
    count = len(drawing.attributes["position"].data) if "position" in drawing.attributes else 0
    if count == 0 or len(drawing.curve_offsets) < 2:  # (an empty drawing: its one offset reads as none)
        return np.zeros((0, 3)), np.zeros(1, np.int32), np.zeros(0, bool), None
    positions = _get(drawing.attributes["position"].data, "vector", count, 3).astype(np.float64)
    offsets = _get(drawing.curve_offsets, "value", len(drawing.curve_offsets), dtype=np.int32)
    selected = np.zeros(count, bool)
    sel = drawing.attributes.get(".selection")
    if sel is not None and sel.data_type == 'BOOLEAN':
        values = _get(sel.data, "value", len(sel.data), dtype=bool)
        if sel.domain == 'POINT':
            selected = values
        elif sel.domain == 'CURVE':
            selected = np.repeat(values, np.diff(offsets))
    timing = drawing.attributes.get("delta_time")
    delta_time = None
    if timing is not None and timing.domain == 'POINT' and timing.data_type == 'FLOAT':
        delta_time = _get(timing.data, "value", count).astype(np.float64)
    return positions, offsets, selected, delta_time


def set_delta_time(drawing, delta_time):
    """Writes a drawing's pen timing (seconds since each stroke's first point), the attribute made
    when missing."""
    timing = drawing.attributes.get("delta_time")
    if timing is None:
        timing = drawing.attributes.new("delta_time", 'FLOAT', 'POINT')
    timing.data.foreach_set("value", np.ascontiguousarray(delta_time, dtype=np.float32))


def active_layer(obj, frame):
    """The layer a new motion's base is read from: the object's active layer (else its first),
    shown and unlocked, and the frame number of its keyframe shown at `frame` (the first keyframe
    with a drawing when `frame` comes before all of them). Returns (layer name, keyframe frame)."""
    layer = _active_layer(obj)
    gp_frame = layer.get_frame_at(frame)
    if gp_frame is None:
        gp_frame = next((f for f in sorted(layer.frames, key=lambda f: f.frame_number) if f.drawing is not None), None)
    if gp_frame is None:
        raise BakeError(f"layer {layer.name!r} of {obj.name!r} has no keyframe with a stroke")
    return layer.name, gp_frame.frame_number


def _grease_pencils():
    """Grease Pencil v3 data: 4.3's bpy.data.grease_pencils_v3, 5.0+'s bpy.data.grease_pencils."""
    return bpy.data.grease_pencils_v3 if VERSION < (5, 0, 0) else bpy.data.grease_pencils


def new_grease_pencil_data(name):
    """New, empty Grease Pencil v3 data."""
    return _grease_pencils().new(name)


def remove_grease_pencil_data(data):
    """Removes Grease Pencil v3 data."""
    _grease_pencils().remove(data)


def ensure_draw_brush(context):
    """Draw mode's brush: Debian's 4.3 ships no brush assets, so the draw tool has no brush and
    draws nothing; then a Pen brush is made, marked as a local asset and activated (the way
    blender-live.md verified; not in background mode). Returns whether one was made. In draw mode."""
    paint = context.scene.tool_settings.gpencil_paint
    if paint.brush is not None or bpy.app.background:  # (nothing is drawn by hand there; asset_mark crashed 4.3)
        return False
    brush = bpy.data.brushes.new("Pen", mode='PAINT_GREASE_PENCIL')
    bpy.data.brushes.create_gpencil_data(brush)
    paint.brush = brush
    brush.asset_mark()
    bpy.ops.brush.asset_activate(asset_library_type='LOCAL', relative_asset_identifier=f"Brush/{brush.name}")
    bpy.ops.wm.tool_set_by_id(name="builtin.brush")
    return True


def find_layer(obj, name):
    """The Grease Pencil layer of that name, or None."""
    return next((layer for layer in obj.data.layers if layer.name == name), None)


def ensure_layer(obj, name):
    """The Grease Pencil layer of that name, made (empty) when missing. Returns (layer, made)."""
    layer = find_layer(obj, name)
    if layer is not None:
        return layer, False
    return obj.data.layers.new(name), True


def ensure_keyframe(layer, frame):
    """The layer's keyframe at exactly `frame`, made (with an empty drawing) when missing."""
    gp_frame = next((f for f in layer.frames if f.frame_number == frame), None)
    return gp_frame if gp_frame is not None else layer.frames.new(frame)


def stroke_frames(obj, layer):
    """The frame numbers of the layer's keyframes whose drawing holds a stroke, in order."""
    out = []
    for gp_frame in layer.frames:
        drawing = gp_frame.drawing
        if drawing is not None and getattr(drawing, "type", 'DRAWING') == 'DRAWING' and len(drawing.curve_offsets) > 1:
            out.append(gp_frame.frame_number)
    return sorted(out)


def read_keyframe_stroke(obj, layer, frame):
    """The last stroke of the layer's keyframe at exactly `frame`: (points_ws N x 3 float64,
    delta_time N float64 or None), or None when that keyframe is missing or holds no stroke."""
    gp_frame = next((f for f in layer.frames if f.frame_number == frame), None)
    return _last_stroke(obj, layer, gp_frame) if gp_frame is not None else None


def read_key_lines(obj, layer):
    """The last stroke of every keyframe of the layer that has one, in frame order:
    [(frame_number, points_ws N x 3 float64)]."""
    keys = []
    for gp_frame in sorted(layer.frames, key=lambda f: f.frame_number):
        stroke = _last_stroke(obj, layer, gp_frame)
        if stroke is not None:
            keys.append((gp_frame.frame_number, stroke[0]))
    return keys


def draw_facing_view(tool_settings):
    """Grease Pencil draws on a plane facing the view (through the object's origin or the 3D
    cursor): looking through a camera, strokes are drawn in its view plane. The Drawing Plane
    (gpencil_sculpt.lock_axis) set to View; a Stroke Placement that projects onto surfaces or other
    strokes (which need not face the view) set to Origin. Returns what changed, in the interface's
    words. Grease Pencil v3's settings: the same in 4.3 and 5.2 (checked in both)."""
    changed = []
    if tool_settings.gpencil_sculpt.lock_axis != 'VIEW':
        tool_settings.gpencil_sculpt.lock_axis = 'VIEW'
        changed.append("Drawing Plane: View")
    if tool_settings.gpencil_stroke_placement_view3d not in {'ORIGIN', 'CURSOR'}:
        tool_settings.gpencil_stroke_placement_view3d = 'ORIGIN'
        changed.append("Stroke Placement: Origin")
    return changed


def draws_facing_view(tool_settings):
    """Whether Grease Pencil draws on a plane facing the view (see draw_facing_view)."""
    return (tool_settings.gpencil_sculpt.lock_axis == 'VIEW'
            and tool_settings.gpencil_stroke_placement_view3d in {'ORIGIN', 'CURSOR'})


# --- Actions and F-curves -------------------------------------------------------------------------

def ensure_action(obj, name, made=None):
    """The action and, 4.4+, the slot a bake writes into; creates what is missing.

    In NLA tweak mode: the tweaked strip's action and slot. Else the object's active action, or a
    new one named `name`. 4.4+: the slot assigned to the object; else the action's slot meant for
    this object (by the identifier it last had, or its name); else a new slot for it. So the slot
    of another object, or of another kind of data, is not taken over.

    made: a list that gets, for each thing created, a function taking it back (see discard).
    """
    made = [] if made is None else made
    anim = obj.animation_data
    if anim is None:
        anim = obj.animation_data_create()
        made.append(obj.animation_data_clear)
    action = anim.action
    if action is None:  # never in tweak mode: there the tweaked strip's action is the active one
        action = bpy.data.actions.new(name)
        anim.action = action
        made.append(lambda: bpy.data.actions.remove(action))  # unassigned with it
    slot = None
    if SLOTTED:
        slot = anim.action_slot
        if slot is None:
            wanted = {anim.last_slot_identifier, "OB" + obj.name} - {""}
            slot = next((s for s in action.slots if s.identifier in wanted
                         and s.target_id_type in {'OBJECT', 'UNSPECIFIED'}), None)
            if slot is None:
                slot = action.slots.new(id_type='OBJECT', name=obj.name)
                made.append(lambda: action.slots.remove(slot))
            anim.action_slot = slot
    return action, slot


def discard(made):
    """Takes back what ensure_action and Channels created, newest first (a bake whose solve
    failed after its F-curves were made)."""
    while made:
        made.pop()()


def transform_animated(obj):
    """Whether obj's own transform has F-curves or drivers in its animation data, or NLA strips
    (taken as moving). Reads only: nothing is created."""
    anim = obj.animation_data
    if anim is None:
        return False
    if any(not d.data_path.startswith("pose.") for d in anim.drivers):
        return True
    if any(len(track.strips) for track in anim.nla_tracks):
        return True
    action = anim.action
    if action is None:
        return False
    if SLOTTED:
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot)
        fcurves = bag.fcurves if bag is not None else ()
    else:
        fcurves = action.fcurves
    return any(not fc.data_path.startswith("pose.") for fc in fcurves)


def bone_keyed_channels(obj, bone_name):
    """The transform channels of a pose bone that have F-curves in obj's active action (and slot),
    as "location", "rotation_quaternion", ...: reads only."""
    anim = obj.animation_data
    if anim is None or anim.action is None:
        return []
    action = anim.action
    if SLOTTED:
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot)
        fcurves = bag.fcurves if bag is not None else ()
    else:
        fcurves = action.fcurves
    base = f'pose.bones["{bpy.utils.escape_identifier(bone_name)}"].'
    return sorted({fc.data_path[len(base):] for fc in fcurves if fc.data_path.startswith(base)
                   and fc.data_path[len(base):] in {"location", "rotation_quaternion", "rotation_euler",
                                                    "rotation_axis_angle", "scale"}})


def _tweaked_strip(obj, anim):
    """The NLA strip being tweaked: the one playing the active action (and slot) whose placement
    is the one Blender's own tweak-mode remapping uses (the same action may be in several strips)."""
    handle = anim.action_slot_handle if SLOTTED else None
    candidates = [strip for track in anim.nla_tracks for strip in track.strips
                  if strip.type == 'CLIP' and strip.action == anim.action
                  and (handle is None or strip.action_slot_handle == handle)]
    if len(candidates) == 1:
        return candidates[0], _strip_time(candidates[0])
    for strip in candidates:
        timing = _strip_time(strip)
        scale = abs(timing.scale) or 1.0
        base, sign = (timing.frame_end, -1.0) if timing.reverse else (timing.frame_start, 1.0)
        probes = (timing.action_frame_start, timing.action_frame_end)
        if all(abs(anim.nla_tweak_strip_time_to_scene(t) - (base + sign * scale * (t - probes[0]))) < 1e-3
               for t in probes):
            return strip, timing
    raise BakeError(f"{obj.name!r} is in NLA tweak mode but the strip being tweaked was not found: "
                    "leave tweak mode and enter it again")


def _strip_time(strip):
    return nla.StripTime(strip.name, strip.frame_start, strip.frame_end, strip.action_frame_start,
                         strip.action_frame_end, strip.scale, strip.repeat, strip.use_reverse)


def scene_to_action(obj):
    """The frames of the action a bake writes into, as a function of scene frames (F floats to F floats).

    Writes nothing, so a bake can check its range first. In NLA tweak mode the tweaked strip's time
    (offset, scale, repeats, reversal): keys there play at the scene frames they were baked for.
    Raises BakeError when that cannot be (a strip timed by an F-curve); the function raises
    BakeError for frames outside the strip or over two of its repeats.
    """
    anim = obj.animation_data
    if anim is None or not anim.use_tweak_mode or anim.action is None:
        return nla.identity
    strip, timing = _tweaked_strip(obj, anim)
    if strip.use_animated_time:
        raise BakeError(f"the strip {strip.name!r} being tweaked has an animated strip time: turn off "
                        "Animated Strip Time, or leave NLA tweak mode")
    return timing.scene_to_action


def key_target(obj, name, made=None):
    """(action, slot or None, scene_to_action) a bake writes its keys into: see ensure_action and
    scene_to_action. Creates the action and slot if needed (noted in made)."""
    to_action = scene_to_action(obj)
    action, slot = ensure_action(obj, name, made)
    return action, slot, to_action


# The keyword of fcurves.new that puts the new F-curve in a group (by name, made if missing), or
# None (4.4 and 4.5: the channelbag's fcurves.new takes none).
_NEW_FCURVE_GROUP = "action_group" if not SLOTTED else ("group_name" if bpy.app.version >= (5, 0, 0) else None)


class Channels:
    """The F-curves of one action (and slot): find, create in a group, in bulk. What it creates is
    noted in made (see discard)."""

    def __init__(self, action, slot, made=None):
        self._made = [] if made is None else made
        if SLOTTED:
            if len(action.layers):
                layer = action.layers[0]
            else:
                layer = action.layers.new("Layer")
                self._made.append(lambda: action.layers.remove(layer))
            if len(layer.strips):
                strip = layer.strips[0]
            else:
                strip = layer.strips.new(type='KEYFRAME')
                self._made.append(lambda: layer.strips.remove(strip))
            bag = strip.channelbag(slot)
            if bag is None:
                bag = strip.channelbag(slot, ensure=True)
                self._made.append(lambda: strip.channelbags.remove(bag))
            self._fcurves, self._groups = bag.fcurves, bag.groups
        else:
            self._fcurves, self._groups = action.fcurves, action.groups
        self._index = {(fc.data_path, fc.array_index): fc for fc in self._fcurves}
        self._group_of = {}

    def get(self, path, index):
        return self._index.get((path, index))

    def ensure(self, path, index, group_name):
        """The F-curve (found or new) in a group: its own if it has one, else `group_name`'s."""
        fc = self._index.get((path, index))
        if fc is not None and fc.group is not None:
            return fc
        group = self._group_of.get(group_name)
        if group is None:
            group = self._groups.get(group_name)
            if group is None:
                group = self._groups.new(group_name)
                self._made.append(lambda: self._remove_group(group_name))
            self._group_of[group_name] = group
        if fc is None:
            # Made in its group where fcurves.new takes one (4.3: action_group, 5.0+: group_name;
            # one call instead of two).
            if _NEW_FCURVE_GROUP is None:
                fc = self._fcurves.new(path, index=index)
            else:
                fc = self._fcurves.new(path, index=index, **{_NEW_FCURVE_GROUP: group_name})
            self._index[(path, index)] = fc
            self._made.append(lambda: self._fcurves.remove(fc))
            if _NEW_FCURVE_GROUP is not None:
                return fc
        fc.group = group
        return fc

    def _remove_group(self, name):
        # By name: 5.x removes a channelbag's group with its last F-curve.
        group = self._groups.get(name)
        if group is not None:
            self._groups.remove(group)

    def all(self):
        return list(self._fcurves)


def existing_fcurves(obj):
    """The F-curves of the object's action (4.4+: of its slot), creating nothing: (the action or
    None, a list of F-curves)."""
    anim = obj.animation_data
    action = anim.action if anim is not None else None
    if action is None:
        return None, []
    if not SLOTTED:
        return action, list(action.fcurves)
    from bpy_extras import anim_utils
    bag = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot) if anim.action_slot else None
    return action, list(bag.fcurves) if bag is not None else []


def remove_fcurve(obj, action, fc):
    """Removes an F-curve of the object's action (4.4+: of its slot's channelbag)."""
    if not SLOTTED:
        action.fcurves.remove(fc)
        return
    from bpy_extras import anim_utils
    anim_utils.action_get_channelbag_for_slot(action, obj.animation_data.action_slot).fcurves.remove(fc)


_KEY_FLOATS = ("co", "handle_left", "handle_right")
_KEY_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")


def read_keyframes(fc):
    """An F-curve's keyframes in bulk: {property: array} (positions and handles, N x 2; the enums
    as their indices)."""
    n = len(fc.keyframe_points)
    out = {}
    for prop in _KEY_FLOATS:
        values = np.empty(2 * n, np.float32)
        fc.keyframe_points.foreach_get(prop, values)
        out[prop] = values
    for prop in _KEY_ENUMS:
        values = np.empty(n, np.int32)
        fc.keyframe_points.foreach_get(prop, values)
        out[prop] = values
    return out


def write_keyframes(fc, keys):
    """Replaces an F-curve's keyframes with read_keyframes' arrays."""
    n = len(keys["interpolation"])
    fc.keyframe_points.clear()
    fc.keyframe_points.add(n)
    for prop in _KEY_FLOATS + _KEY_ENUMS:
        fc.keyframe_points.foreach_set(prop, keys[prop])
    # (no fc.update(): it would compute handles again, and these are the very ones that were kept)


# --- gpu ------------------------------------------------------------------------------------------

def point_shaders():
    """The built-in shaders for square points (at gpu.state.point_size_set's size), coloured per vertex
    and of one colour: 5.x's POINT_FLAT_COLOR and POINT_UNIFORM_COLOR; 4.3 has none of those names,
    its FLAT_COLOR and UNIFORM_COLOR draw points."""
    import gpu
    try:
        return gpu.shader.from_builtin('POINT_FLAT_COLOR'), gpu.shader.from_builtin('POINT_UNIFORM_COLOR')
    except ValueError:
        return gpu.shader.from_builtin('FLAT_COLOR'), gpu.shader.from_builtin('UNIFORM_COLOR')


# --- Bones: shown, selected, Rigify's part ----------------------------------------------------------

def _bone_state(pose_bone):
    """Where a pose bone's selection and hiding live: the pose bone in 5.0+, its Bone before."""
    return pose_bone if hasattr(pose_bone, "hide") else pose_bone.bone


def bone_shown(pose_bone):
    """Whether pose mode shows the bone: not hidden, and in no bone collection or in one that is
    visible (with its parents)."""
    if _bone_state(pose_bone).hide:
        return False
    collections = pose_bone.bone.collections
    return not len(collections) or any(c.is_visible and c.is_visible_ancestors for c in collections)


def rigify_type(pose_bone):
    """The Rigify rig type a pose bone carries ("" for none): Rigify's property while Rigify is
    enabled, else the value stored with the bone (5.0+ keeps add-on properties apart from custom
    properties)."""
    value = getattr(pose_bone, "rigify_type", None)
    if value is None:
        system = getattr(pose_bone, "bl_system_properties_get", None)
        stored = system() if system is not None else pose_bone
        value = stored.get("rigify_type", "") if stored is not None else ""
    return value if isinstance(value, str) else ""
