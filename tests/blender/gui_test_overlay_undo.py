"""In Blender's GUI (issue 20, points 2 and 4): the overlay shows the motion as it is after undo and
redo, and Quick Start's first motion plays as drawn. From Quick Start on a chain (the scene 1-250),
with Show Line on, the pen draws a high arc A on the Path layer (Live bakes it: the scene's playback
range becomes the motion's), then a low arc B (a re-bake). Screenshots through the camera: B's path
drawn and not A's; one Ctrl+Z: A's path and not B's; Ctrl+Z again: nothing drawn (no stroke, no
keys) and the scene's range back to 1-250; redo twice: B's again and the range the motion's; the
motion removed: nothing; Ctrl+Z: B's again. Every wait is on Blender's state (the motion's bake
token, the strokes held, a redraw of the 3D view drawn after it), with a time bound only as a
failure."""

import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_util import view3d

LIVE = {"error": None, "checks": {}}
CHAIN = [(0, -2, 0), (0, -1, 0), (0, 0, 0), (0, 1, 0), (0, 2, 0)]
MOTION = "b0-b3"


def arc(top, n=40):
    y = np.linspace(-8.0, 8.0, n)
    return np.column_stack([np.zeros_like(y), y, top - np.sign(top) * 0.05 * y ** 2])


def build():
    for obj in list(bpy.data.objects):  # (not U.new_scene(): the window's screen must stay)
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 250
    scene.frame_set(1)
    U.add_camera(orthographic=True, location=(40, 0, 0), ortho_scale=24.0)
    arm = U.add_chain("Rig", CHAIN)
    bpy.context.view_layer.objects.active = arm
    arm.select_set(True)
    scene.spacetime_sketch.show_line = True
    return arm


def token():
    item = bpy.data.objects["Rig"].spacetime_sketch.motions.get(MOTION)
    return None if item is None else item.baked


def strokes():
    gp = bpy.data.objects.get("Rig Sketch")
    layer = gp.data.layers.get("Path") if gp is not None else None
    frame = next((f for f in layer.frames if f.frame_number == 1), None) if layer is not None else None
    return 0 if frame is None or frame.drawing is None else len(frame.drawing.strokes)


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    overlay = U.addon("overlay")
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        build()
        bpy.ops.ed.undo_push(message="a chain, nothing else")
    assert G.press("quick_start") == {'FINISHED'}
    yield from G.until(lambda: bpy.context.mode == 'PAINT_GREASE_PENCIL', "draw mode")
    with G.in_view():  # (4.3 ships no brush: Quick Start made one; the draw tool)
        bpy.ops.wm.tool_set_by_id(name="builtin.brush")
    yield from G.redrawn()
    height = window.height
    paths = {}
    for name, top in (("A", 4.0), ("B", -4.0)):
        before = token()
        yield from G.pen(G.on_screen(arc(top), region, height))
        yield from G.until(lambda: token() not in (None, before), f"the Live bake of stroke {name}")
        paths[name] = overlay.shown("Rig", MOTION).centre_ws.copy()
        checks[f"range after {name}"] = (bpy.context.scene.frame_start, bpy.context.scene.frame_end)
    checks["baked frames"] = tuple(bpy.data.objects["Rig"].spacetime_sketch.motions[MOTION].baked_frames)
    # Points of each path, on screen: 9 ticks from 10% to 90% of it (however many frames the pace
    # Blender recorded gave the motion).
    checks["px"] = {name: [xy for xy in G.on_screen(path[np.round(np.linspace(0.1, 0.9, 9) * (len(path) - 1)).astype(int)],
                                                    region, height) if xy is not None]
                    for name, path in paths.items()}

    def shot(label):
        yield from G.redrawn()
        checks[label] = G.screenshot(f"overlay-undo-{label}")
        scene = bpy.context.scene  # (undo loads the data anew)
        checks[f"range {label}"] = (scene.frame_start, scene.frame_end)

    yield from shot("B")
    tokens = {"B": token()}
    steps = (("ctrl+z", "A", 1), ("ctrl+z", "none", 0), ("ctrl+shift+z", "A again", 1), ("ctrl+shift+z", "B again", 2))
    for key, label, count in steps:
        yield from G.park()
        yield from G.undo(key)
        assert strokes() == count, (label, strokes())
        yield from G.until(lambda: overlay.shown("Rig", MOTION) is not None or not token(), "the overlay's bake")
        tokens[label] = token()
        yield from shot(label)
    with G.in_view():
        bpy.ops.object.mode_set(mode='OBJECT')
        bpy.context.view_layer.objects.active = bpy.data.objects["Rig"]
    assert G.press("remove_motion") == {'FINISHED'}
    assert token() is None
    yield from shot("removed")
    yield from G.park()
    yield from G.undo()
    assert token() is not None
    tokens["removal undone"] = token()
    yield from shot("removal undone")
    checks["tokens"] = tokens


def live_checks():
    return G.checks(LIVE)


def drawn(shot, points):
    """The share of the points at which the path's colour (bouncing or following) is drawn."""
    from gui_test_overlay import near
    colours = U.addon("overlay").BEHAVIOUR.values()
    return np.mean([any(near(shot, xy, c) for c in colours) for xy in points])


def test_after_undo_and_redo_the_overlay_draws_the_motion_as_it_is():
    c = live_checks()
    a, b = c["px"]["A"], c["px"]["B"]
    assert len(a) >= 5 and len(b) >= 5
    want = {"B": ("B",), "A": ("A",), "none": (), "A again": ("A",), "B again": ("B",), "removed": (),
            "removal undone": ("B",)}
    for label, shown in want.items():
        for name, points in (("A", a), ("B", b)):
            share = drawn(c[label], points)
            # (drawn: most of the path's places have its colour, the rest under the line of action's,
            # the contacts' or the stroke's marks; not drawn: hardly any)
            assert (share >= 0.6) if name in shown else (share <= 0.2), (label, name, share)
    t = c["tokens"]
    assert t["none"] == "" and t["A"] == t["A again"] != t["B"] == t["B again"] == t["removal undone"]


def test_the_first_motion_plays_as_drawn_and_undo_takes_the_range_back():
    c = live_checks()
    first, last = c["baked frames"]
    assert (first, last) != (1, 250)
    assert c["range after A"] == (first, last) or c["range after A"][1] != 250  # (set by A's bake, the first)
    assert c["range none"] == (1, 250)  # (undone with the first bake)
    assert c["range A again"] == c["range after A"]
