"""In Blender's GUI, with real keys and pointer (xdotool under Xvfb): a Live motion is baked again when
its strokes are edited, not only drawn (issue 14, point 1). In edit mode, G moves all the points of
the base's stroke (Move (Live)): the body follows the moved stroke, and one Ctrl+Z takes the move and
its re-bake back together. In a Dope Sheet, G slides an over-sketched key's keyframe (Slide
Keyframes (Live)): the key's pose moves to the keyframe's new frame; one Ctrl+Z takes it back."""

import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_test_live import CHAIN, arc_a, build
from gui_util import view3d
from sketch_util import distance_to_polyline

LIVE = {"error": None, "checks": {}}
KEY_FRAME = 30


def hump():
    y = np.linspace(-2.0, 2.0, 25)
    return np.column_stack([np.zeros_like(y), y, 1.0 + 1.2 * np.sin(np.pi * (y + 2.0) / 4.0)])


def body(frame):
    return U.evaluated_joints_ws(bpy.context.scene, bpy.data.objects["Rig"], CHAIN, frame)


def stroke_ws():
    gp = bpy.data.objects["Stroke"]
    drawing = next(f for f in gp.data.layers["Layer"].frames if f.frame_number == 1).drawing
    points = np.empty(3 * len(drawing.attributes["position"].data), np.float32)
    drawing.attributes["position"].data.foreach_get("vector", points)
    m = np.array(gp.matrix_world)
    return points.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def key_frame():
    layer = bpy.data.objects["Sketch"].data.layers["Over"]
    return sorted(f.frame_number for f in layer.frames)


def side_view_scene():
    """gui_test_live's scene, its stroke's layer named Layer, seen from the right (the stroke's
    plane facing the view), one undo step. Returns the Grease Pencil object."""
    with G.in_view():
        gp = build()
        gp.data.layers.active.name = "Layer"
        bpy.ops.view3d.view_axis(type='RIGHT')  # looking along -X at the plane x = 0
        bpy.ops.view3d.view_all()
        bpy.ops.ed.undo_push(message="motion baked along A, Live on")
    yield from G.redrawn()
    return gp


def into_edit_mode(gp, region, height):
    """The stroke's object alone selected and active, the pointer at the 3D view's centre, Tab (a
    real key): Grease Pencil edit mode. Returns the centre (screen point)."""
    with G.in_view():
        bpy.ops.object.select_all(action='DESELECT')
        gp.select_set(True)
        bpy.context.view_layer.objects.active = gp
    centre = G.to_screen(region, region.width // 2, region.height // 2, height)
    yield from G.xdotool("mousemove", str(centre[0]), str(centre[1]))
    yield from G.redrawn()
    yield from G.key("Tab", done=lambda: bpy.context.mode == 'EDIT_GREASE_PENCIL', what="edit mode")
    return centre


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    height = window.height
    gp = yield from side_view_scene()
    checks["before"] = body(24)
    # Tab into edit mode, A selects every point, then G with the pointer in the view: moved up, clicked.
    centre = yield from into_edit_mode(gp, region, height)
    checks["mode"] = bpy.context.mode
    yield from G.key("a")
    yield from G.key("g", done=G.modal_running, what="the move (G) started")
    yield from G.xdotool("mousemove", str(centre[0]), str(centre[1] - 60))
    yield from G.redrawn()
    yield from G.xdotool("mousemove", str(centre[0]), str(centre[1] - 120))
    yield from G.redrawn()
    yield from G.xdotool("click", "1")
    yield from G.modal_done()
    checks["moved stroke"] = stroke_ws()
    checks["after move"] = body(24)
    yield from G.undo()
    checks["undone stroke"] = stroke_ws()
    checks["undone"] = body(24)
    with G.in_view():
        bpy.ops.object.mode_set(mode='OBJECT')
    # An over-sketched key at KEY_FRAME; the timeline made a Dope Sheet; its keyframe alone selected.
    ops = U.addon("operations")
    import sketch_util as S
    S.draw("Sketch", "Over", KEY_FRAME, hump())
    rig = bpy.data.objects["Rig"]
    ops.add_key(bpy.context, rig, "b0-b3", "Sketch", "Over", KEY_FRAME, interval=(KEY_FRAME - 8, KEY_FRAME + 8))
    with G.in_view():
        bpy.ops.ed.undo_push(message="key over-sketched")
    checks["key pose"] = body(KEY_FRAME)
    with G.in_view():  # (the Dope Sheet shows the selected objects' keyframes)
        bpy.ops.object.select_all(action='DESELECT')
        bpy.data.objects["Sketch"].select_set(True)
        bpy.context.view_layer.objects.active = bpy.data.objects["Sketch"]
    sheet = next(a for a in bpy.context.screen.areas if a.type in {'DOPESHEET_EDITOR', 'TIMELINE'})
    sheet.ui_type = 'DOPESHEET'
    for obj in bpy.data.objects:
        if obj.type == 'GREASEPENCIL':
            for layer in obj.data.layers:
                for f in layer.frames:
                    f.select = obj.name == "Sketch" and f.frame_number == KEY_FRAME
    sheet_region = next(r for r in sheet.regions if r.type == 'WINDOW')
    yield from G.redrawn()
    x0, y0 = G.to_screen(sheet_region, sheet_region.width // 2, sheet_region.height // 2, height)
    view = sheet_region.view2d
    px_per_10 = view.view_to_region(KEY_FRAME + 10, 0, clip=False)[0] - view.view_to_region(KEY_FRAME, 0,
                                                                                          clip=False)[0]
    checks["px per 10 frames"] = px_per_10
    yield from G.xdotool("mousemove", str(x0), str(y0))
    yield from G.redrawn()
    yield from G.key("g", done=G.modal_running, what="the keyframe's move (G) started")
    for k in (1, 2):  # six frames to the right, in two moves
        yield from G.xdotool("mousemove", str(int(x0 + k * 3 * px_per_10 / 10)), str(y0))
        yield from G.redrawn()
    yield from G.xdotool("click", "1")
    yield from G.modal_done()
    checks["slid to"] = key_frame()
    item = rig.spacetime_sketch.motions["b0-b3"]
    checks["stored key"] = [k.frame for k in item.layers["Over"].keys]
    slid = [f for f in checks["slid to"] if f != KEY_FRAME]
    checks["slid pose"] = body(slid[0]) if slid else None
    checks["old frame pose"] = body(KEY_FRAME)
    yield from G.undo()
    checks["undone slide"] = key_frame()
    checks["undone key pose"] = body(KEY_FRAME)


def live_checks():
    return G.checks(LIVE)


def off(joints, points):
    return distance_to_polyline(joints[:, 1:], points[:, 1:]).max()


def test_moving_the_strokes_points_bakes_the_live_motion_again_in_one_undo_step():
    c = live_checks()
    assert c["mode"] == 'EDIT_GREASE_PENCIL', c["mode"]
    rise = (c["moved stroke"] - arc_a())[:, 2]
    assert rise.min() > 0.5 and np.ptp(rise) < 1e-3, rise  # (the stroke moved up, as a whole)
    assert off(c["before"], arc_a()) < 0.1
    assert off(c["after move"], c["moved stroke"]) < 0.1 and off(c["after move"], arc_a()) > 0.4, c
    np.testing.assert_allclose(c["undone stroke"], arc_a(), atol=1e-5)
    np.testing.assert_allclose(c["undone"], c["before"], atol=1e-6)


def test_sliding_a_keys_keyframe_in_the_dope_sheet_moves_its_pose_in_one_undo_step():
    c = live_checks()
    (slid,) = [f for f in c["slid to"] if f != KEY_FRAME] or [None]
    assert slid is not None and slid > KEY_FRAME, c["slid to"]
    assert c["stored key"] == [slid], c["stored key"]  # the key's time is its keyframe's
    np.testing.assert_allclose(c["slid pose"], c["key pose"], atol=1e-4)  # the key's pose, n frames later
    assert np.abs(c["old frame pose"] - c["key pose"]).max() > 0.05
    assert c["undone slide"] == [KEY_FRAME]
    np.testing.assert_allclose(c["undone key pose"], c["key pose"], atol=1e-6)
