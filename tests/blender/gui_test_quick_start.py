"""In Blender's GUI (issue 14, point 2): Quick Start from a scene with a rig and no camera. Pressed as
the panel's button in the 3D view, it makes a camera from the view (which then looks through it),
the Grease Pencil object and draw mode on its Path layer; the first stroke a real pen draws there
(xdotool under Xvfb) is the motion: Blender's evaluation puts the body on it, without pressing Bake.
In 4.3 (no brush assets in Debian) Quick Start's own Pen brush is what draws."""

import bpy
import numpy as np

import blender_util as U
import gui_util as G
from gui_util import view3d
from sketch_util import distance_to_polyline

LIVE = {"error": None, "checks": {}}
CHAIN = ["b0", "b1", "b2", "b3"]


def build():
    for obj in list(bpy.data.objects):  # (not U.new_scene(): the window's screen must stay)
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    scene.frame_set(1)
    scene.camera = None
    arm = U.add_chain("Rig", [(0, -2, 0), (0, -1, 0), (0, 0, 0), (0, 1, 0), (0, 2, 0)])
    bpy.ops.object.select_all(action='DESELECT')
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    return arm


def body(arm, frame):
    return U.evaluated_joints_ws(bpy.context.scene, arm, CHAIN, frame)


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        arm = build()
        bpy.ops.view3d.view_axis(type='RIGHT')  # looking along -X at the plane x = 0
        bpy.ops.view3d.view_all()
    yield from G.redrawn()
    rv3d = region.data
    checks["view"] = (np.array(rv3d.perspective_matrix), rv3d.is_perspective)
    checks["result"] = G.press("quick_start")
    yield from G.settled()
    cam = bpy.context.scene.camera
    checks["camera"] = cam.name if cam is not None else None
    checks["camera view"] = rv3d.view_perspective
    checks["mode"] = bpy.context.mode
    gp = bpy.context.active_object
    checks["gp"] = (gp.name, gp.type, gp.data.layers.active.name if gp.type == 'GREASEPENCIL' else None)
    if cam is not None:  # a world point seen where the view saw it (normalised device coordinates)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        r = bpy.context.scene.render
        projection = np.array(cam.calc_matrix_camera(depsgraph, x=r.resolution_x, y=r.resolution_y))
        checks["camera matrix"] = projection @ np.array(cam.matrix_world.inverted())
    motion = arm.spacetime_sketch.motions[0]
    checks["motion"] = (motion.name, motion.from_bone, motion.to_bone, motion.live)
    # (path following: xdotool's first move is a hook the automatic choice may take for a hop)
    motion.behavior = 'path'

    checks["keys before"] = len(U.all_keys(arm))
    # The pen draws a long rising wavy line on Path (drawing facing the camera, through the line's
    # first joint): path following (an arc from the ground and back would be a hop).
    y = np.linspace(-7.0, 7.0, 40)
    arc = np.column_stack([np.zeros_like(y), y, 0.25 * y + 0.4 * np.sin(0.5 * y)])
    checks["arc"] = arc
    yield from G.pen(G.on_screen(arc, region, window.height))
    yield from G.until(lambda: U.all_keys(arm) or arm.spacetime_sketch.motions[0].live_error, "Live's bake of the stroke")
    drawing = next(f for f in gp.data.layers["Path"].frames if f.frame_number == 1).drawing
    checks["strokes"] = len(drawing.strokes)
    if len(drawing.strokes):
        last = drawing.strokes[len(drawing.strokes) - 1]
        checks["drawn"] = np.array([tuple(gp.matrix_world @ p.position) for p in last.points])
    checks["live error"] = arm.spacetime_sketch.motions[0].live_error
    checks["keys after"] = len(U.all_keys(arm))
    scene = bpy.context.scene
    bodies = []
    first, last_frame = (scene.frame_start, scene.frame_end)
    anim = arm.animation_data
    if anim is not None and anim.action is not None:
        first, last_frame = (int(f) for f in anim.action.frame_range)
    checks["frames"] = (first, last_frame)
    for frame in np.linspace(first, last_frame, 5)[1:-1]:
        scene.frame_set(int(round(frame)))
        m, p = arm.matrix_world, arm.pose.bones
        bodies.append(np.array([m @ p[n].head for n in CHAIN] + [m @ p[CHAIN[-1]].tail]))
    checks["bodies"] = bodies
    G.screenshot("quick_start_drawn")
    # An over-sketch, as an animator makes one: at a frame of the middle, the panel's Over-sketch Key
    # (draw mode on the motion's Over-sketch layer), then the pen draws a bent line over the body.
    key_frame = (first + last_frame) // 2
    scene.frame_set(key_frame)
    yield from G.redrawn()
    checks["key frame"] = key_frame
    checks["before key"] = body(arm, key_frame)
    checks["draw key"] = G.press("draw_key")
    yield from G.settled()
    checks["key layer"] = bpy.context.active_object.data.layers.active.name
    line = checks["before key"]
    along = np.linspace(0.0, 1.0, 30)
    key_ws = np.array([line[0] + t * (line[-1] - line[0]) for t in along])
    key_ws[:, 2] += 1.2 * np.sin(np.pi * along)  # (a bump: the body bends up there)
    checks["key drawn"] = key_ws
    yield from G.pen(G.on_screen(key_ws, region, window.height))
    key_gp = bpy.context.active_object  # (the stroke as Blender stored it: the pen's, on a loaded machine too)
    key_layer = key_gp.data.layers["Over-sketch"]
    key_drawing = max((f for f in key_layer.frames if f.frame_number <= key_frame), key=lambda f: f.frame_number).drawing
    stored = key_drawing.strokes[len(key_drawing.strokes) - 1]
    checks["key stored"] = np.array([tuple(key_gp.matrix_world @ p.position) for p in stored.points])
    checks["after key"] = body(arm, key_frame)
    checks["live error after key"] = arm.spacetime_sketch.motions[0].live_error
    yield from G.undo()
    arm = bpy.data.objects["Rig"]  # (undo reloaded the data)
    checks["key undone"] = body(arm, key_frame)
    # Speed, as an animator sets it: Tab into edit mode on the Path layer, a box drawn around the
    # middle third of the stroke selects those points, the panel's Set Speed (x2).
    gp = bpy.data.objects["Rig Sketch"]  # (undo reloaded the data)
    scene = bpy.context.scene
    with G.in_view():
        gp.data.layers.active = gp.data.layers["Path"]
        scene.frame_set(1)
    yield from G.redrawn()
    before_keys = U.all_keys(arm)
    path = gp.data.layers["Path"].frames[0].drawing
    times_before = G.attribute(path, "delta_time")
    yield from G.key("Tab", done=lambda: bpy.context.mode == 'EDIT_GREASE_PENCIL', what="edit mode")
    checks["edit mode"] = bpy.context.mode
    drawn_px = np.array(G.on_screen(checks["drawn"], region, window.height))
    n = len(drawn_px)
    first_sel, last_sel = n // 3, 2 * n // 3
    xs = drawn_px[first_sel:last_sel + 1, 0]
    left, right = int(xs.min()) - 3, int(xs.max()) + 3
    box_top, box_bottom, _, _ = G.region_box(region, window.height)  # (the box stays inside the view)
    top = max(int(drawn_px[:, 1].min()) - 40, box_top + 5)
    bottom = min(int(drawn_px[:, 1].max()) + 40, box_bottom - 5)
    # (moved in steps: Blender sees a drag, then a box)
    corners = [(left + t * (right - left), top + t * (bottom - top)) for t in [0.0, *np.linspace(0.1, 1.0, 8)]]
    checks["box"] = yield from G.drag(corners, "the box selection")
    selected = G.attribute(path, ".selection").astype(bool)
    checks["selected"] = np.flatnonzero(selected)
    checks["inside box"] = np.flatnonzero((drawn_px[:, 0] >= left) & (drawn_px[:, 0] <= right))
    checks["set speed"] = G.press("set_speed", factor=2.0, ease=0.0)
    yield from G.settled()
    checks["times"] = (times_before, G.attribute(path, "delta_time"))
    after_keys = U.all_keys(arm)
    checks["keys changed by speed"] = any(not np.array_equal(after_keys[k], before_keys[k]) for k in before_keys)
    with G.in_view():
        bpy.ops.object.mode_set(mode='OBJECT')


def live_checks():
    return G.checks(LIVE)


def test_quick_start_makes_a_camera_from_the_view_and_looks_through_it():
    c = live_checks()
    assert c["result"] == {'FINISHED'}, c
    assert c["camera"] == "Sketch Camera" and c["camera view"] == 'CAMERA', c
    view, _ = c["view"]
    for p in ([0.0, 1.5, 0.5], [0.0, -3.0, -1.0], [0.0, 4.0, 2.0]):
        p4 = np.append(p, 1.0)
        by_view, by_camera = view @ p4, c["camera matrix"] @ p4
        # Across the view's wider side (x) the same; the render's aspect may differ from the view's.
        assert abs(by_view[0] / by_view[3] - by_camera[0] / by_camera[3]) < 1e-3, (by_view, by_camera)


def test_quick_start_goes_to_draw_mode_on_path_with_a_live_motion():
    c = live_checks()
    assert c["mode"] == 'PAINT_GREASE_PENCIL' and c["gp"] == ("Rig Sketch", 'GREASEPENCIL', "Path"), c
    assert c["motion"] == ("b0-b3", "b0", "b3", True), c
    assert c["keys before"] == 0


def test_the_first_stroke_the_pen_draws_is_the_motion():
    c = live_checks()
    assert c["strokes"] == 1 and c["live error"] == "", c
    assert c["keys after"] > 0, c
    drawn = c["drawn"]
    # (the pen drew the arc: what Blender stored of it within 1 of the 14 units' line; a loaded machine
    # merges the pen's moves, 4.3 smooths the fewer samples left: 0.5 was once exceeded)
    gap = distance_to_polyline(drawn[:, 1:], c["arc"][:, 1:])
    assert gap.max() < 1.0, (gap.max(), len(drawn), np.round(drawn[:, 1:], 2).tolist())
    for body in c["bodies"]:  # on the stroke, within a tenth of the body's length (a jittery pen)
        off = distance_to_polyline(body[:, 1:], drawn[:, 1:]).max()
        assert off < 0.1 * 4.0, (off, c["frames"], body, c["drawn"][::8])


def test_an_over_sketch_drawn_with_the_pen_bends_the_body_there_and_ctrl_z_takes_it_back():
    c = live_checks()
    assert c["draw key"] == {'FINISHED'} and c["key layer"] == "Over-sketch", c
    assert c["live error after key"] == "", c["live error after key"]
    moved = np.abs(c["after key"] - c["before key"]).max()
    assert moved > 0.3, moved  # the pose at the key's frame changed...
    # ... onto the stroke the pen drew, as Blender stored it (within a tenth of the body: a jittery pen)
    assert distance_to_polyline(c["key stored"][:, 1:], c["key drawn"][:, 1:]).max() < 0.5  # (the pen drew the bump)
    off = distance_to_polyline(c["after key"][:, 1:], c["key stored"][:, 1:]).max()
    assert off < 0.1 * 4.0, (off, np.round(c["key stored"][:, 1:], 2).tolist())
    np.testing.assert_allclose(c["key undone"], c["before key"], atol=1e-6)  # one Ctrl+Z: stroke and re-bake


def test_points_boxed_in_edit_mode_get_their_speed_set_and_the_motion_follows():
    c = live_checks()
    assert c["edit mode"] == 'EDIT_GREASE_PENCIL', c["edit mode"]
    assert c["set speed"] == {'FINISHED'}, c["set speed"]
    selected = set(c["selected"].tolist())
    assert selected and selected <= set(c["inside box"].tolist()) | {min(selected), max(selected)}, (
        sorted(selected), c["inside box"])
    before, after = c["times"]
    steps_before, steps_after = np.diff(before), np.diff(after)
    inside = [k for k in range(len(steps_before)) if k in selected and k + 1 in selected]
    outside = [k for k in range(len(steps_before)) if k not in selected and k + 1 not in selected]
    assert len(inside) >= 5
    np.testing.assert_allclose(steps_after[inside], steps_before[inside] / 2.0, rtol=1e-4, atol=1e-7)  # twice as fast there (float32 times)
    np.testing.assert_allclose(steps_after[outside], steps_before[outside], rtol=1e-5, atol=1e-7)  # as drawn elsewhere
    assert c["keys changed by speed"]  # and the Live motion baked again
