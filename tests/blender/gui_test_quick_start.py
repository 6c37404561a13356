"""In Blender's GUI (issue 14, point 2): Quick Start from a scene with a rig and no camera. Pressed as
the panel's button in the 3D view, it makes a camera from the view (which then looks through it),
the Grease Pencil object and draw mode on its Path layer; the first stroke a real pen draws there
(xdotool under Xvfb) is the motion: Blender's evaluation puts the body on it, without pressing Bake.
In 4.3 (no brush assets in Debian) Quick Start's own Pen brush is what draws."""

import bpy
import numpy as np
import pytest
from bpy_extras import view3d_utils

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


def on_screen(points_ws, region, height):
    out = []
    for p in points_ws:
        x, y = view3d_utils.location_3d_to_region_2d(region, region.data, p)
        out.append(G.to_screen(region, x, region.height - y, height))
    return out


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.dismiss_splash()
    window, area, region = view3d()
    with G.in_view():
        arm = build()
        bpy.ops.view3d.view_axis(type='RIGHT')  # looking along -X at the plane x = 0
        bpy.ops.view3d.view_all()
    yield 1.0
    rv3d = region.data
    checks["view"] = (np.array(rv3d.perspective_matrix), rv3d.is_perspective)
    checks["result"] = G.press("quick_start")
    yield 1.5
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
    yield from G.pen(on_screen(arc, region, window.height))
    yield 1.0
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
    with G.in_view():
        bpy.ops.object.mode_set(mode='OBJECT')


def live_checks():
    if LIVE["error"]:
        pytest.fail("live() failed:\n" + LIVE["error"])
    return LIVE["checks"]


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
    assert distance_to_polyline(drawn[:, 1:], c["arc"][:, 1:]).max() < 0.5  # (the pen drew the arc)
    for body in c["bodies"]:  # on the stroke, within a tenth of the body's length (a jittery pen)
        off = distance_to_polyline(body[:, 1:], drawn[:, 1:]).max()
        assert off < 0.1 * 4.0, (off, c["frames"], body, c["drawn"][::8])
