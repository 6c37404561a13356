# SPDX-License-Identifier: GPL-3.0-or-later
"""Live motions after any edit of their strokes (issue 14, point 1), not only the edits the Live
macros wrap (live.py): points deleted or dissolved from the X menu, smoothed, subdivided, moved by
the Tweak tool; strokes erased; keyframes dragged, deleted or duplicated in the Dope Sheet; the
Grease Pencil object moved.

Every bake stamps the motion with a fingerprint of the strokes it read (stamp(): each layer's
world matrix, keyframes' frames, points' positions and pen timing), stored on the motion, so that
undo restores it together with the keys it goes with. A depsgraph handler notes the Grease Pencil
objects whose data changed; once no edit is running (no stroke, transform or Grease Pencil modal
operator: never mid-stroke, never mid-drag) a timer re-bakes the live motions whose strokes no
longer match their stamp, and nothing else: a macro's own re-bake, a selection or a frame change
bakes nothing. After undo or redo the same check runs over every live motion: in Grease Pencil
edit mode an undo step holds only the strokes, and a re-bake outside a step's push is caught up
there, so keys and strokes always agree (the keys are derived: the same strokes give the same
keys, bit for bit). A motion with no stamp yet (a file from before stamps) is stamped on sight,
not baked: opening a file re-bakes nothing.

Re-bakes made here are not undo steps of their own: in edit mode Blender's undo steps hold only
the Grease Pencil data, and elsewhere the next step pushed holds them, while undoing past it is
caught up as above.
"""

import hashlib

import bpy
import numpy as np

from . import compat, store

_dirty = set()        # names of Grease Pencil objects changed since the last check; "*": every one
_state = {"busy": False}
RETRY = 0.1           # seconds between checks while an edit is running
EDITING = ("GREASE_PENCIL_OT_", "TRANSFORM_OT_", "SPACETIME_SKETCH_OT_", "SCULPT_OT_", "PAINT_OT_")


def fingerprint(item):
    """The fingerprint (hex) of the strokes a stored motion reads: per layer, its Grease Pencil
    object's name, layer, world-from-layer matrix, and per keyframe its frame, the points' positions
    (layer space), stroke offsets and pen timing."""
    h = hashlib.blake2b(digest_size=16)
    for layer in item.layers:
        obj = layer.stroke
        h.update(f"|{layer.kind}|{obj.name if obj is not None else ''}|{layer.gp_layer}|".encode())
        gp_layer = compat.find_layer(obj, layer.gp_layer) if obj is not None and obj.type == 'GREASEPENCIL' else None
        if gp_layer is None:
            continue
        h.update(np.array(compat.layer_to_world(obj, gp_layer), np.float64).tobytes())
        for frame in gp_layer.frames:
            positions, offsets, _selected, delta_time = compat.drawing_points(frame.drawing)
            h.update(np.int64(frame.frame_number).tobytes())
            h.update(positions.tobytes())
            h.update(offsets.tobytes())
            h.update(b"" if delta_time is None else delta_time.tobytes())
    return h.hexdigest()


def stamp(arm, name):
    """Stamps motion `name` of `arm` with its strokes' fingerprint (called by every bake)."""
    item = arm.spacetime_sketch.motions.get(name)
    if item is not None:
        item.live_strokes = fingerprint(item)


def _gp_objects(item):
    return {layer.stroke.name for layer in item.layers if layer.stroke is not None}


def stale(objects=None):
    """[(armature object, motion name)] of the live motions (reading one of `objects`, Grease
    Pencil object names; None: any) whose strokes differ from their stamp. Unstamped ones are
    stamped, not listed."""
    out = []
    for arm, item in store.stored_motions():
        if not item.live or (objects is not None and not _gp_objects(item) & objects):
            continue
        now = fingerprint(item)
        if not item.live_strokes:
            item.live_strokes = now
        elif now != item.live_strokes:
            out.append((arm, item.name))
    return out


def _editing():
    wm = bpy.context.window_manager
    return wm is not None and any(op.bl_idname.startswith(EDITING) or "BRUSH_STROKE" in op.bl_idname
                                  for window in wm.windows for op in window.modal_operators)


def catch_up(report):
    """Re-bakes the live motions whose strokes changed since their last bake (of the objects noted
    changed). Returns the (armature name, motion name) baked; a motion that cannot use its strokes
    keeps its keys, its reason in its Live message and report({'WARNING'}, ...)
    (live.rebake_motions). The timer's operator calls it; headless, tests do."""
    from . import live
    objects = None if "*" in _dirty else set(_dirty)
    _dirty.clear()
    todo = stale(objects)
    if not todo:
        return []
    _state["busy"] = True
    try:
        return live.rebake_motions(bpy.context, todo, report)
    finally:
        _state["busy"] = False


class SPACETIME_SKETCH_OT_live_catch_up(bpy.types.Operator):
    """Bake again the live motions whose strokes changed (after an edit no Live macro wraps)"""

    bl_idname = "spacetime_sketch.live_catch_up"
    bl_label = "Live Catch Up"
    bl_options = {'INTERNAL'}  # (no undo step of its own: see the module's docstring)

    def execute(self, context):
        catch_up(self.report)
        return {'FINISHED'}

    # From the timer, invoked: a modal step, so that Blender keeps its reports (a script's call of a
    # plain operator only prints them) and a warning reaches the status bar and the Info editor.
    def invoke(self, context, event):
        self._timer = context.window_manager.event_timer_add(0.0, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        context.window_manager.event_timer_remove(self._timer)
        catch_up(self.report)
        return {'FINISHED'}


def _tick():
    if _editing():
        return RETRY
    wm = bpy.context.window_manager
    window = wm.windows[0] if wm is not None and len(wm.windows) else None
    if window is None:
        return None
    try:
        with bpy.context.temp_override(window=window):  # (its reports then reach the status bar)
            bpy.ops.spacetime_sketch.live_catch_up('INVOKE_DEFAULT')
    except RuntimeError as exc:  # (a context it cannot run in: tried again after the next change)
        print(f"Space-Time Sketch: Live could not bake again: {exc}")
    return None


def _schedule():
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=0.0)


@bpy.app.handlers.persistent
def _changed(_scene, depsgraph):
    if _state["busy"]:
        return
    for update in depsgraph.updates:
        obj = update.id
        if isinstance(obj, bpy.types.Object) and obj.type == 'GREASEPENCIL' and (
                update.is_updated_geometry or update.is_updated_transform):
            _dirty.add(obj.original.name)
    if _dirty and not bpy.app.background:
        _schedule()


@bpy.app.handlers.persistent
def _undone(_scene):
    _dirty.add("*")
    if bpy.app.background:  # (no event loop, no timers)
        catch_up(lambda _kind, message: print(message))
    else:
        _schedule()


@bpy.app.handlers.persistent
def _loaded(_):
    _dirty.clear()


HANDLERS = ((lambda: bpy.app.handlers.depsgraph_update_post, _changed),
            (lambda: bpy.app.handlers.undo_post, _undone), (lambda: bpy.app.handlers.redo_post, _undone),
            (lambda: bpy.app.handlers.load_post, _loaded))


def register():
    bpy.utils.register_class(SPACETIME_SKETCH_OT_live_catch_up)
    for handlers, handler in HANDLERS:
        handlers().append(handler)


def unregister():
    for handlers, handler in HANDLERS:
        if handler in handlers():
            handlers().remove(handler)
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    _dirty.clear()
    bpy.utils.unregister_class(SPACETIME_SKETCH_OT_live_catch_up)
