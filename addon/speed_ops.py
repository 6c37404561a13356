# SPDX-License-Identifier: GPL-3.0-or-later
"""Set Speed and Even Speed (issue 14, point 4): in Grease Pencil edit mode, the selected points of
a stroke (a space-time curve) drawn faster, slower or at an even speed. The points' recorded times
(`delta_time`) are rewritten (speed.py does the arithmetic), so the body squashes or stretches
there; a stroke drawn without timing gets an even one first (as long as the scene's range). Then
the live motions that read the layer are baked again, in the same undo step (live.rebake_layers)."""

import bpy
import numpy as np

from . import compat, speed
from .errors import BakeError


def _edited_drawings(context):
    """[(layer, drawing)] of the active Grease Pencil object's shown, unlocked layers at the current
    frame."""
    gp = context.active_object
    out = []
    for layer in gp.data.layers:
        if layer.hide or layer.lock:
            continue
        frame = layer.get_frame_at(context.scene.frame_current)
        if frame is not None and frame.drawing is not None and getattr(frame.drawing, "type", 'DRAWING') == 'DRAWING':
            out.append((layer, frame.drawing))
    return out


def retime(context, change):
    """Applies change(points, times, selected) -> times to every stroke with selected points of
    the active object's drawings at the current frame. Returns (strokes re-timed, points selected,
    the layers re-timed, strokes given timing)."""
    scene = context.scene
    untimed_duration = (scene.frame_end - scene.frame_start) * scene.render.fps_base / scene.render.fps
    strokes = points_selected = given = 0
    layers = []
    for layer, drawing in _edited_drawings(context):
        positions, offsets, selected, delta_time = compat.drawing_points(drawing)
        touched = False
        times = np.zeros(len(positions)) if delta_time is None else delta_time.copy()
        for a, b in zip(offsets[:-1], offsets[1:]):
            sel = selected[a:b]
            if b - a < 2 or not (sel[:-1] & sel[1:]).any():
                continue
            own = times[a:b] - times[a]
            if delta_time is None or not own[-1] > 0.0:  # (drawn without timing: an even one first)
                own = speed.even_timing(positions[a:b], untimed_duration)
                given += 1
            times[a:b] = change(positions[a:b], own, sel)
            strokes += 1
            points_selected += int(sel.sum())
            touched = True
        if touched:
            compat.set_delta_time(drawing, times)
            layers.append(layer.name)
    if not strokes:
        raise BakeError("select two or more neighbouring points of a stroke (in edit mode, on a shown and unlocked "
                        "layer at this frame) to set their speed")
    context.active_object.data.update_tag()
    return strokes, points_selected, layers, given


class _Retime(bpy.types.Operator):
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == 'GREASEPENCIL' and context.mode == 'EDIT_GREASE_PENCIL'

    def execute(self, context):
        from .live import rebake_layers
        try:
            strokes, points, layers, given = retime(context, self.change)
        except BakeError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        gp = context.active_object
        baked = rebake_layers(context, [(gp.name, layer) for layer in layers], self.report)
        words = [f"{self.what} on {points} points of {strokes} stroke{'s' if strokes != 1 else ''}"]
        if given:
            words.append(f"{given} stroke{'s' if given != 1 else ''} without pen timing given an even one first")
        if baked:
            words.append(f"re-baked {', '.join(repr(name) for _, name in baked)}")
        self.report({'INFO'}, "; ".join(words))
        return {'FINISHED'}


class SPACETIME_SKETCH_OT_set_speed(_Retime):
    """The selected points of the stroke drawn faster (a factor above 1) or slower (below 1), eased into the \
points around them: the body stretches where it goes faster and squashes where it slows down"""

    bl_idname = "spacetime_sketch.set_speed"
    bl_label = "Set Speed"

    factor: bpy.props.FloatProperty(name="Factor", default=2.0, min=0.05, max=20.0, soft_min=0.2, soft_max=5.0,
                                    description="How many times as fast as drawn (2: twice as fast, 0.5: half as fast)")
    ease: bpy.props.FloatProperty(name="Ease", default=0.5, min=0.0, soft_max=2.0,
                                  description="How far the change fades into the unselected points on each side, "
                                              "as a fraction of the selection's length (0: only the selection)")

    @property
    def what(self):
        return f"Set Speed x{self.factor:g}"

    def change(self, points, times, selected):
        sel = selected[:-1] & selected[1:]
        length = np.linalg.norm(np.diff(points, axis=0), axis=1)[sel].sum()
        return speed.set_speed(points, times, selected, self.factor, falloff=self.ease * length)


class SPACETIME_SKETCH_OT_even_speed(_Retime):
    """The selected points of the stroke drawn at an even speed (each run of them taking the time it took)"""

    bl_idname = "spacetime_sketch.even_speed"
    bl_label = "Even Speed"

    what = "Even Speed"

    def change(self, points, times, selected):
        return speed.even_speed(points, times, selected)


def _stroke_menu(self, context):
    self.layout.separator()
    self.layout.operator(SPACETIME_SKETCH_OT_set_speed.bl_idname)
    self.layout.operator(SPACETIME_SKETCH_OT_even_speed.bl_idname)


# (Grease Pencil v3's edit-mode Stroke menu: the same name in 4.3 and 5.2)
MENU = "VIEW3D_MT_edit_greasepencil_stroke"
classes = (SPACETIME_SKETCH_OT_set_speed, SPACETIME_SKETCH_OT_even_speed)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    menu = getattr(bpy.types, MENU, None)
    if menu is not None:
        menu.append(_stroke_menu)


def unregister():
    menu = getattr(bpy.types, MENU, None)
    if menu is not None:
        menu.remove(_stroke_menu)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
