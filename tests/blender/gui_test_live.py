"""In Blender's GUI, with a real pen stroke (xdotool under Xvfb): a Live motion is baked again by the
stroke itself (issue 14, point 1). A chain b0..b3 baked along a high arc A; Live on; in draw mode, on
the base's layer, the pen draws a low arc B: Blender's evaluation then puts the body on B (the last
stroke of the base's keyframe), not on A, without pressing Bake. One Ctrl+Z takes the stroke and its
re-bake back together (the keys are A's again, the stroke gone). A stroke the motion cannot use
(shorter than the body) keeps the last keys and says why in the panel's Live message. With Live
off, a stroke re-bakes nothing."""

import json
import os

import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_util import view3d
from sketch_util import distance_to_polyline

LIVE = {"error": None, "checks": {}}
FRAMES = (1, 48)
# The pen's pace drawing B (seconds): fast over its first half, a pause, slow over the rest. The pause
# is long (2 s) so that a loaded machine, taking pen events in bursts 0.3-0.5 s apart, still records
# it as a pause (0.8 s was recorded as a gap barely twice the others'); what is checked is what
# Blender recorded.
PEN_POINTS, FAST, SLOW, PAUSE, PAUSE_AT = 120, 0.01, 0.03, 2.0, 60
CHAIN = ["b0", "b1", "b2", "b3"]


def arc_a():
    y = np.linspace(-8.0, 8.0, 40)
    return np.column_stack([np.zeros_like(y), y, 3.0 - 0.05 * y ** 2])


def arc_b(n=40):
    y = np.linspace(-8.0, 8.0, n)
    return np.column_stack([np.zeros_like(y), y, -3.0 + 0.05 * y ** 2])


def build():
    # Not U.new_scene(): reloading the home file under a live UI would swap the window's screen.
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES
    scene.frame_set(1)
    U.add_camera(orthographic=True, location=(40, 0, 0), ortho_scale=24.0)
    U.add_chain("Rig", [(0, -2, 0), (0, -1, 0), (0, 0, 0), (0, 1, 0), (0, 2, 0)])
    bpy.ops.object.select_all(action='DESELECT')
    bpy.ops.object.grease_pencil_add(type='EMPTY', location=(0, 0, 0))
    gp = bpy.context.active_object
    gp.name = "Stroke"
    layer = gp.data.layers.active
    frame = next((f for f in layer.frames if f.frame_number == 1), None) or layer.frames.new(1)
    G.add_stroke_to(frame.drawing, [tuple(p) for p in arc_a()])
    # (path following: a pen's hook at the stroke's start is not taken for a hop)
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=FRAMES, behavior="path")
    rig = bpy.data.objects["Rig"]
    rig.spacetime_sketch.motions["b0-b3"].live = True
    return gp


def pen_ready(gp):
    """Draw mode on the stroke's object, its layer active; 4.3 (Debian ships no brush assets) given a
    brush of its own as blender-live.md says."""
    with G.in_view():
        bpy.context.view_layer.objects.active = gp
        gp.select_set(True)
        if bpy.context.mode != 'PAINT_GREASE_PENCIL':
            bpy.ops.object.mode_set(mode='PAINT_GREASE_PENCIL')
        paint = bpy.context.scene.tool_settings.gpencil_paint
        if paint.brush is None:
            brush = bpy.data.brushes.new("Pen", mode='PAINT_GREASE_PENCIL')
            bpy.data.brushes.create_gpencil_data(brush)
            paint.brush = brush
            brush.asset_mark()
            bpy.ops.brush.asset_activate(asset_library_type='LOCAL', relative_asset_identifier='Brush/Pen')
        bpy.ops.wm.tool_set_by_id(name="builtin.brush")


def strokes(gp):
    frame = next((f for f in gp.data.layers.active.frames if f.frame_number == 1), None)
    return 0 if frame is None or frame.drawing is None else len(frame.drawing.strokes)


def body_yz(frame):
    """Blender's evaluation of the chain's joints at a frame, in the plane x = 0 (y, z)."""
    return U.evaluated_joints_ws(bpy.context.scene, bpy.data.objects["Rig"], CHAIN, frame)[:, 1:]


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        gp = build()
        bpy.ops.view3d.view_axis(type='RIGHT')  # looking along -X: the plane x = 0 faces the view
        bpy.ops.ed.undo_push(message="motion baked along A, Live on")
    ts = bpy.context.scene.tool_settings
    ts.gpencil_sculpt.lock_axis, ts.gpencil_stroke_placement_view3d = 'AXIS_X', 'ORIGIN'
    yield from G.redrawn()
    with G.in_view():
        bpy.ops.view3d.view_all()
    yield from G.redrawn()
    pen_ready(gp)
    yield from G.redrawn()
    height = window.height
    checks["on A"] = body_yz(24)
    checks["strokes before"] = strokes(gp)
    # B drawn at a pen's pace: fast, a pause with the pen held down at its middle, then slow. (What
    # the tests expect comes from the times Blender recorded, whatever survived of that pace.)
    rig = bpy.data.objects["Rig"]
    keys = U.all_keys(rig)

    def mid_stroke():  # (the pen down and still: nothing baked yet)
        now = U.all_keys(rig)
        return now.keys() == keys.keys() and all(np.array_equal(now[k], keys[k]) for k in keys)
    b = arc_b(PEN_POINTS)
    steps = [FAST] * PAUSE_AT + [SLOW] * (len(b) - 1 - PAUSE_AT)
    operations = U.addon("operations")
    original = operations.rebake
    seen = []
    operations.rebake = lambda *a: seen.append(original(*a)) or seen[-1]  # (the bake Live made: what it said)
    try:
        checks["keys mid-stroke"] = yield from G.pen_paced(G.on_screen(b, region, height), steps,
                                                           pause_at=PAUSE_AT, pause=PAUSE, during=mid_stroke)
        yield from G.until(lambda: seen, "Live's bake of the stroke")
    finally:
        operations.rebake = original
    checks["B bake"] = [x.line() for x in seen]
    gp = bpy.data.objects["Stroke"]
    checks["strokes after"] = strokes(gp)
    drawing = next(f for f in gp.data.layers.active.frames if f.frame_number == 1).drawing
    positions, offsets, _selected, delta_time = U.addon("compat").drawing_points(drawing)
    m = np.array(gp.matrix_world)
    checks["drawn"] = positions[offsets[-2]:offsets[-1]] @ m[:3, :3].T + m[:3, 3]  # (the last stroke, world)
    checks["drawn times"] = None if delta_time is None else delta_time[offsets[-2]:offsets[-1]]
    checks["after B"] = body_yz(24)
    checks["B bodies"] = np.array([body_yz(f) for f in range(FRAMES[0], FRAMES[1] + 1)])
    checks["B centres"] = np.array([centre_yz(x) for x in checks["B bodies"]])
    with open(os.path.join(U.tmp_dir(), "pen-stroke.json"), "w") as f:  # (what Blender recorded, and the motion)
        json.dump({"position": checks["drawn"].tolist(), "delta_time": None if delta_time is None else checks["drawn times"].tolist(),
                   "bodies": checks["B bodies"].tolist(), "bake": checks["B bake"], "blender": bpy.app.version_string}, f)
    gp = yield from undone()
    checks["strokes undone"] = strokes(gp)
    checks["undone"] = body_yz(24)
    # A stroke the motion cannot use (much shorter than the body): the last keys stay, and why shows.
    pen_ready(gp)
    yield from G.redrawn()
    short = np.column_stack([np.zeros(8), np.linspace(-0.6, 0.6, 8), np.full(8, -1.0)])
    live_error = lambda: bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"].live_error  # noqa: E731
    yield from G.pen(G.on_screen(short, region, height))
    yield from G.until(live_error, "Live's message about the short stroke")
    checks["strokes short"] = strokes(bpy.data.objects["Stroke"])
    checks["short"] = body_yz(24)
    checks["live error"] = live_error()
    from gui_test_first_minutes import info_editor_reports
    checks["short reports"] = info_editor_reports()  # (the status bar shows the last of them)
    gp = yield from undone()
    # Live off: a stroke re-bakes nothing.
    bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"].live = False
    pen_ready(gp)  # (undo reloaded the data)
    yield from G.redrawn()
    yield from G.pen(G.on_screen(arc_b(), region, height))
    checks["strokes not live"] = strokes(bpy.data.objects["Stroke"])
    checks["not live"] = body_yz(24)
    with G.in_view():
        bpy.ops.object.mode_set(mode='OBJECT')


def undone():
    """A real Ctrl+Z, waited for (the undo step applied); the stroke's object again (undo reloaded
    the data)."""
    yield from G.undo()
    return bpy.data.objects["Stroke"]


def centre_yz(joints_yz):
    seg = np.linalg.norm(np.diff(joints_yz, axis=0), axis=1)
    return ((joints_yz[1:] + joints_yz[:-1]) * 0.5 * seg[:, None]).sum(axis=0) / seg.sum()


def live_checks():
    return G.checks(LIVE)


def off(joints, points):
    return distance_to_polyline(joints, points[:, 1:]).max()


def test_a_stroke_drawn_on_a_live_motions_layer_bakes_it_again():
    c = live_checks()
    assert c["strokes after"] == c["strokes before"] + 1, c  # (a real stroke, drawn by the pen)
    assert off(c["on A"], arc_a()) < 0.1 and off(c["on A"], arc_b()) > 1.0, c
    # The body on the stroke the pen drew (B as it lies on the drawing plane), far from A.
    # (within a tenth of the body's length: the bake follows the stroke smoothed, the pen's is jittery)
    assert off(c["after B"], c["drawn"]) < 0.1 * 4.0, (off(c["after B"], c["drawn"]), c)
    assert off(c["drawn"][:, 1:], arc_b()) < 0.5  # (the pen drew B)
    assert off(c["after B"], arc_a()) > 1.0, c


def test_the_pens_pace_is_the_motions_timing_and_nothing_bakes_mid_stroke():
    """Where Blender recorded the pen's pause (its stored times: a stretch of the stroke much slower
    than the rest, gui_util.recorded_pauses), the body lingers: its root spends there about the
    frames the pause's recorded time is worth at the rate the motion takes the stroke's recorded time,
    and as many frames per recorded second as after the pause. What the pen meant to draw at plays no
    part (a loaded machine records another pace); with no pause recorded there is nothing to check,
    and the test fails saying so. (test_pen_pause checks the same headless, from a stored stroke.)"""
    c = live_checks()
    assert c["keys mid-stroke"] is True, c["keys mid-stroke"]  # (the pen held down: the old keys)
    times = c["drawn times"]
    assert times is not None, "Blender recorded no pen timing for the stroke"
    pace = G.pace_followed(c["drawn"][:, 1:], times, c["B bodies"])
    why = (pace, c["B bake"], np.round(times, 3).tolist())
    assert pace["pauses"], ("Blender recorded no pause in the stroke: its timing has nothing to be checked on",) + why
    for pause in pace["pauses"]:
        # (a motion ignoring the pen's times spends its share of the length there: 1/4 of this at most)
        assert pause["frames"] >= 3 and pause["frames"] >= 0.5 * pause["expected"], why
    after, pause = pace["after the last pause"], pace["pauses"][-1]
    assert after["frames"] >= 3 and after["seconds"] > 0, why
    per_second = after["frames"] / after["seconds"]
    assert abs(pause["frames"] - per_second * pause["seconds"]) <= 0.35 * per_second * pause["seconds"] + 1, why


def test_one_ctrl_z_takes_the_stroke_and_its_rebake_back():
    c = live_checks()
    assert c["strokes undone"] == c["strokes before"], c
    np.testing.assert_allclose(c["undone"], c["on A"], atol=1e-6)


def test_with_live_off_a_stroke_bakes_nothing():
    c = live_checks()
    assert c["strokes not live"] == c["strokes before"] + 1, c
    np.testing.assert_allclose(c["not live"], c["on A"], atol=1e-6)


def test_a_stroke_the_motion_cannot_use_keeps_the_last_keys_and_says_why():
    c = live_checks()
    assert c["strokes short"] == c["strokes before"] + 1, c
    np.testing.assert_allclose(c["short"], c["on A"], atol=1e-6)
    assert "shorter than the body" in c["live error"], c["live error"]
    assert any("kept its keys" in line and "shorter than the body" in line for line in c["short reports"]), \
        c["short reports"]

