# SPDX-License-Identifier: GPL-3.0-or-later
"""The panel's operators: each one call of operations.py, one undo step (keys and motion stack
together), errors in the status bar."""

import bpy

from .errors import BakeError

_MODES = {'OBJECT', 'POSE', 'PAINT_GREASE_PENCIL', 'EDIT_GREASE_PENCIL', 'SCULPT_GREASE_PENCIL',
          'WEIGHT_GREASE_PENCIL', 'VERTEX_GREASE_PENCIL'}


def panel_armature(context):
    """The armature the panel shows: the active object when it is one, else the scene's choice."""
    obj = context.active_object
    if obj is not None and obj.type == 'ARMATURE':
        return obj
    return context.scene.spacetime_sketch.armature


def active_motion(context):
    """(armature, the active motion's stored item) or (armature, None)."""
    arm = panel_armature(context)
    if arm is None:
        return None, None
    store = arm.spacetime_sketch
    if not len(store.motions):
        return arm, None
    return arm, store.motions[min(max(store.active_motion, 0), len(store.motions) - 1)]


class Baked:
    """What an operator that baked says: the full line (summary.line(), with `what` done first, its
    warnings whole) to the Info editor, then a short line that fits the status bar, in the
    interface's words; with a warning about the strokes, that line is a warning in a few words."""

    def __init__(self, summary, what=""):
        self.summary, self.what = summary, what

    def status(self):
        """The status bar's line (BakeSummary.status_line: the warning in a few words, see Info)."""
        return self.summary.status_line(self.what[:1].upper() + self.what[1:])

    def report(self, op):
        prefix = f"{self.what}; " if self.what else ""
        op.report({'INFO'}, prefix + self.summary.line())
        op.report({'WARNING'} if self.summary.warnings else {'INFO'}, self.status())


class _Operation(bpy.types.Operator):
    """Runs self.run(context), reporting its BakeError in one line (CANCELLED: nothing changed)."""

    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.mode in _MODES

    def execute(self, context):
        try:
            message = self.run(context)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        return self.finished(message)

    def finished(self, message):
        """Reports what run() gave (a Baked, or a line); FINISHED."""
        if isinstance(message, Baked):
            message.report(self)
        elif message:
            self.report({'INFO'}, message)
        return {'FINISHED'}

    def motion(self, context):
        arm, m = active_motion(context)
        if arm is None:
            raise BakeError("choose an armature first (select it, or pick it in the panel)")
        if m is None:
            raise BakeError(f"armature {arm.name!r} has no motion yet: bake one first")
        context.scene.spacetime_sketch.armature = arm
        return arm, m.name


def then_bake(arm, name, drawn="the stroke"):
    """How what was just set up gets baked, in the state the user is in: by Live when `drawn` is
    finished (the motion is Live), else by pressing Bake."""
    item = arm.spacetime_sketch.motions.get(name)
    return f"Live bakes it when you finish {drawn}" if item is not None and item.live else "then press Bake"


def _new_from_draft(context, bake=True):
    """A new motion from the panel's draft fields: baked (the first Bake), or only stored (New Motion)."""
    from . import operations
    from . import motion as M
    s = context.scene.spacetime_sketch
    arm = panel_armature(context)
    missing = [what for what, given in (("a stroke (Grease Pencil object)", s.stroke is not None),
                                        ("an armature", arm is not None),
                                        ("the body line's From and To bones", bool(s.from_bone and s.to_bone)))
               if not given]
    if missing:
        hint = " (From Selected Bones fills them in pose mode)" if "From" in missing[-1] else ""
        raise BakeError(f"choose {', '.join(missing[:-1]) + ' and ' if len(missing) > 1 else ''}{missing[-1]} first{hint}")
    s.armature = arm
    name = M.unique_name(M.default_name(s.from_bone, s.to_bone), set(arm.spacetime_sketch.motions.keys()))
    make = operations.bake_new if bake else operations.create_motion
    # As long as the drawing (when drawn with a pen), from the current frame: where the animator is.
    out = make(context, s.stroke.name, arm.name, s.from_bone, s.to_bone, camera=s.camera.name if s.camera else "",
               motion=name, start=context.scene.frame_current)
    arm.spacetime_sketch.motions[name].live = True  # (a motion made in the GUI: Live, live.py)
    return Baked(out) if bake else (f"new motion {name!r} of {arm.name!r} (Live): set it up; it bakes when you "
                                    "finish a stroke on its layers, or with Bake")


# From the panel, a bake shows its progress and can be cancelled when it has this many frames (a
# Bake All: its motions' frames in all; about a second's work); shorter, it bakes at once.
MODAL_FRAMES = 2000


class _Stepped(_Operation):
    """An operation that, run from the panel (invoke) when it is long, works in steps with Blender's
    progress between them (the cursor's counter and the status bar's text); Esc, or an error
    half-way, puts everything back as it was (transaction.Snapshot of self.armatures()). A script's
    call, or headless, runs it at once (execute: self.run).

    self.stepped(context) is a generator that checks first (BakeError: nothing written) and yields
    None when the work is short (it is then run to its end at once), else (steps in all, the status
    bar's text); then after each step (steps done, the text), and returns the message (run()'s)."""

    def armatures(self, context):
        """The armatures whose keys, settings and motions the steps may write before their last."""
        raise NotImplementedError

    def cancelled(self, done, total):
        """The line Esc reports, `done` of `total` steps done."""
        raise NotImplementedError

    def invoke(self, context, event):
        from . import transaction
        if context.window is None:
            return self.execute(context)
        self._snapshot = None
        try:
            self._snapshot = transaction.Snapshot(self.armatures(context))
            self._steps = self.stepped(context)
            first = next(self._steps)  # (checked: nothing written on an error)
            if first is None:  # (short: at once, no progress to show)
                return self.finished(self._run_out())
        except BakeError as exc:
            if self._snapshot is not None:
                self._snapshot.restore()
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self._total, status = first
        self._done = 0
        wm = context.window_manager
        wm.progress_begin(0, max(1, self._total))
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set(status)
        return {'RUNNING_MODAL'}

    def _run_out(self):
        """The steps left, at once; their message."""
        while True:
            try:
                next(self._steps)
            except StopIteration as end:
                return end.value

    def _finish(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == 'ESC':
            self._steps.close()
            self._snapshot.restore()
            self._finish(context)
            self.report({'WARNING'}, self.cancelled(self._done, self._total))
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'RUNNING_MODAL'}  # (nothing else while baking: the scene must not change underneath)
        try:
            self._done, status = next(self._steps)
        except StopIteration as end:
            self._finish(context)
            return self.finished(end.value)
        except BakeError as exc:
            self._snapshot.restore()
            self._finish(context)
            self.report({'ERROR'}, f"{exc} ({self.bl_label}: nothing written)")
            return {'CANCELLED'}
        context.window_manager.progress_update(self._done)
        context.workspace.status_text_set(status)
        return {'RUNNING_MODAL'}


class SPACETIME_SKETCH_OT_bake(_Stepped):
    """Bake the active motion from its strokes (a new motion from the fields above when the armature has none); \
Esc cancels a long one, nothing written"""

    bl_idname = "spacetime_sketch.bake"
    bl_label = "Bake"

    def run(self, context):  # (a script's call, or headless: all at once)
        from . import operations
        arm, m = active_motion(context)
        if m is None:
            return _new_from_draft(context)
        context.scene.spacetime_sketch.armature = arm
        return Baked(operations.rebake(context, arm, m.name))

    # From the panel: a long motion solved a few hundred frames a step (operations.rebake_steps), its
    # keys written at the last step (stopped before it, nothing to put back).
    def armatures(self, context):
        return []

    def stepped(self, context):
        from . import operations
        arm, m = active_motion(context)
        if m is None:  # (a new motion from the draft: at once)
            yield None
            return _new_from_draft(context)
        context.scene.spacetime_sketch.armature = arm
        steps = operations.rebake_steps(context, arm, m.name)
        frames = next(steps)

        def status(solved):
            then = "; writing its keys" if solved == frames else ""
            return f"Bake: {solved:,} of {frames:,} frames of {m.name!r} solved{then} (Esc to cancel)"
        yield (frames, status(0)) if frames >= MODAL_FRAMES else None
        while True:
            try:
                solved = next(steps)
            except StopIteration as end:
                return Baked(end.value)
            yield solved, status(solved)

    def cancelled(self, done, total):
        return f"Bake cancelled after {done:,} of {total:,} frames: nothing written (the motion as it was)"


class SPACETIME_SKETCH_OT_bake_all(_Stepped):
    """Bake every motion of the armature (each checked before any is written); Esc cancels, nothing written"""

    bl_idname = "spacetime_sketch.bake_all"
    bl_label = "Bake All"

    def _armature(self, context):
        arm = panel_armature(context)
        if arm is None or not len(arm.spacetime_sketch.motions):
            raise BakeError("the armature has no motions to bake")
        return arm

    def run(self, context):  # (a script's call, or headless: all at once)
        from . import operations, transaction
        arm = self._armature(context)
        snapshot = transaction.Snapshot([arm])
        try:
            summaries = operations.rebake_all(context, [arm])
        except BakeError:  # (a motion refused after others were written: those put back too)
            snapshot.restore()
            raise
        return _baked_all(len(summaries), arm)

    # From the panel: one motion per step (operations.rebake_all_steps).
    def armatures(self, context):
        return [self._armature(context)]

    def stepped(self, context):
        from . import operations
        arm = self._armature(context)
        steps = operations.rebake_all_steps(context, [arm])
        total, frames = next(steps)  # (every motion checked: nothing written on an error)

        def status(done, last=""):
            baked = f"; baked {last!r}" if last else ""
            return f"Bake All: {done} of {total} motions of {arm.name!r}{baked} (Esc to cancel)"
        yield (total, status(0)) if frames >= MODAL_FRAMES else None
        done = 0
        for _, name, _ in steps:
            done += 1
            yield done, status(done, name)
        return _baked_all(done, arm)

    def cancelled(self, done, total):
        return f"Bake All cancelled after {done} of {total} motions: nothing written (every motion as it was)"


def _baked_all(count, arm):
    return f"baked {count} motion{'s' if count != 1 else ''} of {arm.name!r}"


class SPACETIME_SKETCH_OT_new_motion(_Operation):
    """Make a new motion from the stroke, body line and camera chosen above (set it up, then Bake)"""

    bl_idname = "spacetime_sketch.new_motion"
    bl_label = "New Motion"

    def run(self, context):
        return _new_from_draft(context, bake=False)


class SPACETIME_SKETCH_OT_remove_motion(_Operation):
    """Remove the active motion (the keys it baked stay)"""

    bl_idname = "spacetime_sketch.remove_motion"
    bl_label = "Remove Motion"

    def run(self, context):
        from . import operations
        arm, name = self.motion(context)
        operations.remove_motion(arm, name)
        return f"removed motion {name!r} (its keys stay)"


class SPACETIME_SKETCH_OT_copy_motion(_Operation):
    """Copy the active motion, with its layers and strokes, to another armature's body line and bake it there"""

    bl_idname = "spacetime_sketch.copy_motion"
    bl_label = "Copy To"

    def run(self, context):
        from . import operations
        arm, name = self.motion(context)
        s = context.scene.spacetime_sketch
        if s.copy_armature is None or not s.copy_from or not s.copy_to:
            raise BakeError("choose the armature to copy to and its body line's From and To bones")
        target = s.copy_armature
        from . import motion as M
        new_name = M.unique_name(M.default_name(s.copy_from, s.copy_to), set(target.spacetime_sketch.motions.keys()))
        return Baked(operations.copy_motion(context, arm, name, target, s.copy_from, s.copy_to, new_name=new_name),
                     f"copied motion {name!r} to {target.name!r}")


def _free_gp_layer(motion, prefix):
    """A name for a new Grease Pencil layer of the motion's base object: prefix, or prefix.001 ...
    (none of the motion's layers on that object reads it)."""
    from . import motion as M
    return M.unique_name(prefix, {layer.gp_layer for layer in motion.layers if layer.stroke == motion.base.stroke})


def _show_new_layer(arm, name, motion, gp_layer=None):
    """The motion's new (last) layer made the active one of its list; with gp_layer, that Grease
    Pencil layer of the base's object made active (the next stroke is drawn there)."""
    from . import compat
    item = arm.spacetime_sketch.motions[name]
    item.active_layer = len(item.layers) - 1
    if gp_layer is not None:
        gp = bpy.data.objects[motion.base.stroke]
        gp.data.layers.active = compat.find_layer(gp, gp_layer)


class SPACETIME_SKETCH_OT_add_layer(_Operation):
    """Add an over-sketch layer to the active motion (its Grease Pencil layer made when missing)"""

    bl_idname = "spacetime_sketch.add_layer"
    bl_label = "Add Over-sketch Layer"

    def run(self, context):
        from . import operations, store
        arm, name = self.motion(context)
        motion = store.read_motion(arm, name)
        layer = operations.add_layer(context, arm, name, gp_layer=_free_gp_layer(motion, "Over-sketch"))
        _show_new_layer(arm, name, motion)
        return f"added layer {layer!r} to motion {name!r}"


class SPACETIME_SKETCH_OT_add_wave_layer(_Operation):
    """Add a wave layer to the active motion, on a Grease Pencil layer of its own (made and made
    active): the stroke drawn there next is the wave, travelling through the line underneath"""

    bl_idname = "spacetime_sketch.add_wave_layer"
    bl_label = "Add Wave Layer"

    def run(self, context):
        from . import operations, store
        from . import motion as M
        arm, name = self.motion(context)
        motion = store.read_motion(arm, name)
        gp_layer = _free_gp_layer(motion, "Wave")
        layer = operations.add_layer(context, arm, name, gp_layer=gp_layer, kind=M.WAVE)
        _show_new_layer(arm, name, motion, gp_layer)
        return (f"added the wave layer {layer!r} to motion {name!r}: draw the wave on its Grease Pencil layer; "
                + then_bake(arm, name, "the wave"))


class SPACETIME_SKETCH_OT_add_secondary_layer(_Operation):
    """Add a secondary line to the active motion: the bones selected in pose mode (two: the active
    one is its To end), driven by the key lines drawn next on a Grease Pencil layer of its own (made
    and made active), seen through the motion's camera (set another in the layer's details)"""

    bl_idname = "spacetime_sketch.add_secondary_layer"
    bl_label = "Add Secondary Line"

    def run(self, context):
        from . import compat, operations, store
        from .selection import chain_from_selection
        arm, name = self.motion(context)
        if context.mode != 'POSE':
            raise BakeError("select the secondary line's bones in pose mode first (two: the active one is its end)")
        armature, first, last = chain_from_selection(context)
        if armature != arm.name:
            raise BakeError(f"the bones selected are of {armature!r}, not of {arm.name!r} whose motion this is")
        motion = store.read_motion(arm, name)
        gp_layer = _free_gp_layer(motion, "Secondary")
        gp = bpy.data.objects[motion.base.stroke]
        compat.ensure_layer(gp, gp_layer)
        layer = operations.add_secondary_layer(context, arm, name, first, last, gp.name, gp_layer)
        _show_new_layer(arm, name, motion, gp_layer)
        return (f"added the secondary line {first}..{last} to motion {name!r} (layer {layer!r}): draw its key lines on "
                f"the Grease Pencil layer {gp_layer!r}, one per keyframe; " + then_bake(arm, name, "each line"))


class SPACETIME_SKETCH_OT_add_can(_Operation):
    """Add a twist can at the current frame, in the middle of the body line, on the active twist
    layer (or a new one, Twist): then set where it sits and how far it rolls, and Bake"""

    bl_idname = "spacetime_sketch.add_can"
    bl_label = "Add Twist Can"

    def run(self, context):
        from . import operations, store
        from . import motion as M
        arm, name = self.motion(context)
        motion = store.read_motion(arm, name)
        item = arm.spacetime_sketch.motions[name]
        active = item.layers[item.active_layer] if 0 <= item.active_layer < len(item.layers) else None
        layer = active.name if active is not None and active.kind == M.TWIST else next(
            (x.name for x in motion.layers if x.kind == M.TWIST), "Twist")
        frame = float(context.scene.frame_current)
        taken = {c.s for x in motion.layers if x.name == layer for c in x.cans if c.frame == frame}
        s = next(v for v in (0.5, 0.0, 1.0, 0.25, 0.75) if v not in taken) if len(taken) < 5 else 0.5
        operations.add_twist_can(context, arm, name, (s, frame, 0.0), layer_name=layer)
        item = arm.spacetime_sketch.motions[name]
        index = next(k for k, x in enumerate(item.layers) if x.name == layer)
        item.active_layer = index
        twist = item.layers[index]
        twist.active_can = next(k for k, c in enumerate(twist.cans) if c.frame == frame and abs(c.s - s) < 1e-6)
        how = ("turn its dial in the viewport to roll it (Live bakes each turn)" if item.live
               else "turn its dial or set its Roll, then press Bake")
        return f"added a twist can at {s:g} of the line, frame {frame:g}, to layer {layer!r}: {how}"


class SPACETIME_SKETCH_OT_remove_can(_Operation):
    """Remove the active can of the active twist layer (the motion is baked again)"""

    bl_idname = "spacetime_sketch.remove_can"
    bl_label = "Remove Twist Can"

    def run(self, context):
        from . import operations
        arm, name = self.motion(context)
        item = arm.spacetime_sketch.motions[name]
        layer = item.layers[item.active_layer] if 0 <= item.active_layer < len(item.layers) else None
        if layer is None or layer.kind != 'twist' or not 0 <= layer.active_can < len(layer.cans):
            raise BakeError("select a can of a twist layer to remove")
        can = layer.cans[layer.active_can]
        operations.remove_twist_can(context, arm, name, layer.name, can.s, can.frame)
        return f"removed the can at {can.s:g}@{can.frame:g} from layer {layer.name!r}"


class _LayerOperation(_Operation):
    index: bpy.props.IntProperty(default=-1, options={'SKIP_SAVE'})

    def layer(self, context):
        arm, name = self.motion(context)
        item = arm.spacetime_sketch.motions[name]
        index = self.index if self.index >= 0 else item.active_layer
        if not 0 <= index < len(item.layers):
            raise BakeError(f"motion {name!r} has no layer {index}")
        return arm, name, item, index


class SPACETIME_SKETCH_OT_remove_layer(_LayerOperation):
    """Remove the active layer from the motion (its strokes stay) and bake again"""

    bl_idname = "spacetime_sketch.remove_layer"
    bl_label = "Remove Layer"

    def run(self, context):
        from . import operations
        arm, name, item, index = self.layer(context)
        layer = item.layers[index].name
        summary = operations.edit_layer(context, arm, name, layer, remove=True)
        item = arm.spacetime_sketch.motions[name]
        item.active_layer = min(index, len(item.layers) - 1)
        return Baked(summary, f"removed layer {layer!r}")


class SPACETIME_SKETCH_OT_move_layer(_LayerOperation):
    """Move the active layer up or down the stack and bake again"""

    bl_idname = "spacetime_sketch.move_layer"
    bl_label = "Move Layer"
    direction: bpy.props.EnumProperty(items=[("up", "Up", ""), ("down", "Down", "")])

    def run(self, context):
        from . import operations
        arm, name, item, index = self.layer(context)
        layer = item.layers[index].name
        summary = operations.edit_layer(context, arm, name, layer, move=self.direction)
        item = arm.spacetime_sketch.motions[name]
        item.active_layer = next(k for k, x in enumerate(item.layers) if x.name == layer)
        return Baked(summary, f"moved layer {layer!r} {self.direction}")


class SPACETIME_SKETCH_OT_mute_layer(_LayerOperation):
    """Mute or unmute the layer (a muted layer does not apply) and bake again"""

    bl_idname = "spacetime_sketch.mute_layer"
    bl_label = "Mute Layer"

    def run(self, context):
        from . import operations
        arm, name, item, index = self.layer(context)
        layer = item.layers[index]
        mute = not layer.mute
        summary = operations.edit_layer(context, arm, name, layer.name, mute=mute)
        return Baked(summary, f"{'muted' if mute else 'unmuted'} layer {item.layers[index].name!r}")


class SPACETIME_SKETCH_OT_draw_key(_Operation):
    """Over-sketch a key at this frame: draw over the body on the motion's over-sketch layer (made when missing); a Live motion bakes it when the stroke is finished"""

    bl_idname = "spacetime_sketch.draw_key"
    bl_label = "Over-sketch Key"

    def run(self, context):
        from . import compat, operations, store
        from . import motion as M
        arm, name = self.motion(context)
        motion = store.read_motion(arm, name)
        item = arm.spacetime_sketch.motions[name]
        active = item.layers[item.active_layer] if 0 <= item.active_layer < len(item.layers) else None
        if active is not None and active.kind == M.OVERSKETCH:
            layer_name = active.name
        else:
            layer_name = next((x.name for x in motion.layers if x.kind == M.OVERSKETCH), None)
            if layer_name is None:
                layer_name = operations.add_layer(context, arm, name, gp_layer="Over-sketch")
        motion = store.read_motion(arm, name)
        layer = motion.layer(layer_name)
        gp = bpy.data.objects.get(layer.stroke)
        if gp is None:
            raise BakeError(f"the Grease Pencil object {layer.stroke!r} of layer {layer_name!r} is gone")
        gp_layer, _ = compat.ensure_layer(gp, layer.gp_layer)
        compat.ensure_keyframe(gp_layer, context.scene.frame_current)
        gp.data.layers.active = gp_layer
        item.active_layer = next(k for k, x in enumerate(item.layers) if x.name == layer_name)
        context.scene.spacetime_sketch.armature = arm
        draw_mode_on(context, gp)
        return (f"draw the key over the body on layer {gp_layer.name!r} at frame {context.scene.frame_current}; "
                + then_bake(arm, name, "the key"))


def draw_mode_on(context, gp):
    """Grease Pencil object gp alone selected, active and in draw mode (the next stroke is drawn on
    its active layer)."""
    if context.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    for obj in context.view_layer.objects.selected:
        obj.select_set(False)
    gp.select_set(True)
    context.view_layer.objects.active = gp
    bpy.ops.object.mode_set(mode='PAINT_GREASE_PENCIL')


def bake_camera(context):
    """The camera the panel's bake sees through: the active motion's, else (no motion yet) the new
    motion's Camera field's, else the scene's. BakeError when there is none."""
    scene = context.scene
    _, m = active_motion(context)
    if m is not None:
        if m.camera is None and m.camera_name:
            raise BakeError(f"the camera {m.camera_name!r} of motion {m.name!r} was deleted: choose another camera")
        chosen, whose = m.camera, f"motion {m.name!r}"
    else:
        chosen, whose = scene.spacetime_sketch.camera, "the new motion"
    cam = chosen if chosen is not None else scene.camera
    if cam is None:
        raise BakeError(f"scene {scene.name!r} has no camera: add one, or choose the Camera of {whose}")
    if cam.type != 'CAMERA':
        raise BakeError(f"the scene's camera {cam.name!r} is not a camera object")
    return cam


def _view3d(context):
    """The 3D view the operator acts in: the context's, else the first of the screen's (None headless)."""
    space = context.space_data
    if space is not None and space.type == 'VIEW_3D':
        return space
    screen = context.screen
    for area in (screen.areas if screen is not None else ()):
        if area.type == 'VIEW_3D':
            return area.spaces.active
    return None


class SPACETIME_SKETCH_OT_look_through_camera(_Operation):
    """Look through the bake's camera (the motion's, else the scene's) and let Grease Pencil draw on a plane \
facing it: a stroke drawn then is seen by the bake as it was drawn"""

    bl_idname = "spacetime_sketch.look_through_camera"
    bl_label = "Look Through Camera"

    @classmethod
    def poll(cls, context):
        return True

    def run(self, context):
        return look_through(context, bake_camera(context))


def look_through(context, cam):
    """The 3D view looks through camera object `cam`, Grease Pencil drawing on a plane facing it.
    Returns what was done, in the interface's words."""
    from . import compat
    changed = compat.draw_facing_view(context.scene.tool_settings)
    plane = "Grease Pencil draws facing the view" + (f" ({', '.join(changed)})" if changed else "")
    space = _view3d(context)
    if space is None:
        return f"{plane}; no 3D view to look through camera {cam.name!r}"
    if cam != context.scene.camera or space.use_local_camera:
        # Another camera than the scene's: the view's own (the scene's, which renders, is left alone).
        space.use_local_camera = cam != context.scene.camera
        space.camera = cam
    space.region_3d.view_perspective = 'CAMERA'
    return f"looking through camera {cam.name!r}; {plane}"


class SPACETIME_SKETCH_OT_use_selected_bones(bpy.types.Operator):
    """Make the bones selected in pose mode the body line's ends (two bones: the active one is the To bone; one
bone: a one-segment line)"""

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
        arm = bpy.data.objects[armature]
        s.armature = arm
        _, m = active_motion(context)
        if m is not None:
            m.from_bone, m.to_bone = first, last
        else:
            s.from_bone, s.to_bone = first, last
        self.report({'INFO'}, f"body line of {armature!r}: from {first!r} to {last!r}")
        return {'FINISHED'}


classes = (SPACETIME_SKETCH_OT_bake, SPACETIME_SKETCH_OT_bake_all, SPACETIME_SKETCH_OT_new_motion,
           SPACETIME_SKETCH_OT_remove_motion, SPACETIME_SKETCH_OT_copy_motion, SPACETIME_SKETCH_OT_add_layer,
           SPACETIME_SKETCH_OT_add_wave_layer, SPACETIME_SKETCH_OT_add_can, SPACETIME_SKETCH_OT_remove_can,
           SPACETIME_SKETCH_OT_add_secondary_layer,
           SPACETIME_SKETCH_OT_remove_layer, SPACETIME_SKETCH_OT_move_layer, SPACETIME_SKETCH_OT_mute_layer,
           SPACETIME_SKETCH_OT_draw_key, SPACETIME_SKETCH_OT_use_selected_bones,
           SPACETIME_SKETCH_OT_look_through_camera)


register, unregister = bpy.utils.register_classes_factory(classes)
