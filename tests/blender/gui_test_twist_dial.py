"""In Blender's GUI, with real pointer input (xdotool under Xvfb): a twist can is a dial on the body
line in the 3D viewport (issue 13, point 2). A motion along an arc with a twist layer holding a can at
the line's middle at frame 1; the twist layer active, frame 1, the view looking along the line: the
dial is drawn (its orange ring, found in a screenshot around the can's place on screen), and a drag
around it turns the can's roll by the angle dragged through (Bake then applies it). At frame 2
(no can there) no dial is drawn. Ctrl+Z takes the turn back."""

import math
import os

import bpy
import numpy as np
import pytest
from bpy_extras import view3d_utils

import blender_util as U
import gui_util as G
from gui_util import view3d

LIVE = {"error": None, "checks": {}}


def build():
    # Not U.new_scene(): reloading the home file under a live UI would swap the window's screen.
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 41
    U.add_camera(orthographic=True)
    y = np.linspace(-7, 7, 30)
    U.add_stroke("Stroke", np.column_stack([np.zeros_like(y), y, 2 - 0.08 * y ** 2]))
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 4, 0)])
    ops = U.addon("operations")
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=(1, 41))
    ops.add_twist(bpy.context, arm, "b0-b3", [(0.5, 1, 0.0)])
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj == arm)
    bpy.context.view_layer.objects.active = arm
    item = arm.spacetime_sketch.motions["b0-b3"]
    item.active_layer = next(k for k, layer in enumerate(item.layers) if layer.kind == 'twist')
    scene.frame_set(1)
    return arm


def can_on_screen(arm, region, height):
    """The can's place on the line (the line's middle) at the current frame, in screen pixels."""
    gizmos = U.addon("gizmos")
    points, s = gizmos.line_points_ws(arm, "b0", "b3")
    centre = gizmos.dial_matrix(points, s, 0.5).translation
    rv3d = region.data
    x, y = view3d_utils.location_3d_to_region_2d(region, rv3d, centre)
    return G.to_screen(region, x, region.height - y, height)


def dial_pixels(name, space, centre):
    """The screen pixels the viewport's gizmos draw within 200 px of `centre` (screen x, y): a
    screenshot with gizmos shown against one with them hidden (the navigation gizmo, in a corner,
    lies outside): their (x, y)."""
    yield from G.redrawn()
    shown = G.screenshot(name)
    space.show_gizmo = False
    yield from G.redrawn()
    hidden = G.screenshot(name + "-hidden")
    space.show_gizmo = True
    yield from G.redrawn()
    changed = np.abs(shown.astype(int) - hidden.astype(int)).max(axis=2) > 30
    ys, xs = np.nonzero(changed)
    keep = np.hypot(xs - centre[0], ys - centre[1]) < 200
    return xs[keep], ys[keep]


def ring_radius(xs, ys, centre):
    """How far from `centre` the dial's ring lies, in pixels (None: nothing drawn there)."""
    if len(xs) < 20:
        return None
    return float(np.median(np.hypot(xs - centre[0], ys - centre[1])))


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        arm = build()
        bpy.ops.view3d.view_axis(type='FRONT')  # looking along +Y: along the line
        bpy.ops.view3d.view_selected()
        bpy.ops.ed.undo_push(message="built")
    yield from G.redrawn()
    height = window.height
    centre = can_on_screen(arm, region, height)
    os.makedirs(G.shots_dir(), exist_ok=True)
    space = area.spaces.active
    xs, ys = yield from dial_pixels("dial-at-frame-1", space, centre)
    radius = ring_radius(xs, ys, centre)
    checks["radius"] = radius
    layer = lambda: bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"].layers["Twist"]  # noqa: E731
    checks["before"] = layer().cans[0].angle
    if radius is not None:
        # A drag around the dial: from its right, a quarter turn counter-clockwise on screen.
        points = [(centre[0] + radius * math.cos(a), centre[1] - radius * math.sin(a))
                  for a in np.linspace(0.0, 0.5 * math.pi, 16)]
        checks["drag"] = yield from G.drag(points, "the dial's drag")
        checks["after"] = layer().cans[0].angle
        yield from G.undo()
        checks["undone"] = layer().cans[0].angle
    bpy.context.scene.frame_set(2)
    yield from G.park()
    yield from G.redrawn()
    xs, ys = yield from dial_pixels("no-dial-at-frame-2", space, centre)
    checks["radius at frame 2"] = ring_radius(xs, ys, centre)


def live_checks():
    return G.checks(LIVE)


def test_the_can_is_a_dial_on_the_line_at_its_frame():
    checks = live_checks()
    assert checks["radius"] is not None and 10 < checks["radius"] < 200, checks
    assert checks["radius at frame 2"] is None, checks  # (no can at frame 2: no dial)


def test_dragging_the_dial_turns_the_cans_roll_and_ctrl_z_takes_it_back():
    checks = live_checks()
    turned = checks["after"] - checks["before"]
    assert 0.25 * math.pi < abs(turned) < 0.75 * math.pi, checks  # (about the quarter turn dragged)
    assert checks["undone"] == pytest.approx(checks["before"], abs=1e-6), checks
