"""In Blender's GUI, with real keys and pen (xdotool under Xvfb): a Live motion is baked again after
edits no Live macro wraps, and after the eraser (issue 14, point 1). In edit mode, X > Points (the
Delete menu) deletes the last third of the stroke's points (Blender's own operator): once it is done, the add-on's check
bakes the motion again from the shorter stroke; Ctrl+Z brings the points back and the motion with
them. In draw mode, the pen with Ctrl held (the eraser) rubs out the stroke's first part: the
motion is baked again in the same undo step (Draw (Live)'s erase variant), and one Ctrl+Z takes the
erasing and its re-bake back together. In object mode, Blender's own G moves the Grease Pencil
object: the motion follows once the move is done, and one Ctrl+Z takes both back."""

import bpy
import numpy as np
import pytest

import blender_util as U
import gui_util as G
from gui_test_live import arc_a, body_yz, off, pen_ready
from gui_test_first_minutes import info_editor_reports
from gui_test_live_edits import into_edit_mode, side_view_scene
from gui_util import view3d

LIVE = {"error": None, "checks": {}}
END = 48
# Debian's 4.3 ships no brush assets, so no eraser brush: the brush stroke's erase mode (Ctrl) crashes
# it (Quick Start makes it a Pen, not an eraser)
HAS_ERASER = bpy.app.version >= (4, 4, 0)


def stroke_points(gp):
    """The points of every stroke of the layer's keyframe at frame 1, world = layer space (N x 3),
    and the strokes' point counts."""
    drawing = next(f for f in gp.data.layers["Layer"].frames if f.frame_number == 1).drawing
    n = len(drawing.attributes["position"].data)
    points = np.empty(3 * n, np.float32)
    drawing.attributes["position"].data.foreach_get("vector", points)
    return points.reshape(-1, 3).astype(float), [len(s.points) for s in drawing.strokes]


def same_points(a, b):
    return a[1] == b[1] and np.array_equal(a[0], b[0])


def deleted():
    """A live() step: Return (the Delete menu's Points), waited for until the stroke lost points, then
    for Live's re-bake."""
    before = stroke_points(bpy.data.objects["Stroke"])
    yield from G.key("Return", done=lambda: not same_points(stroke_points(bpy.data.objects["Stroke"]), before),
                     what="the points deleted")
    yield from G.settled()


def baked_from_the_strokes():
    watch = U.addon("watch")
    item = bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"]
    return item.live_strokes == watch.fingerprint(item)


def undone():
    """Ctrl+Z, then the stroke's object again (an undo may reload the file's data)."""
    yield from G.undo()
    return bpy.data.objects["Stroke"]


def edited_then_undone(checks, edit):
    """After an edit of the stroke: its points, the body at a few frames and whether the motion is
    baked from the strokes as they are (checks[edit], [after edit], [edit baked]); then Ctrl+Z and
    the points and body again ([undone edit], [undone edit body]). Returns the stroke's object."""
    gp = bpy.data.objects["Stroke"]
    checks[edit] = stroke_points(gp)
    checks[f"after {edit}"] = [body_yz(f) for f in (1, 24, END)]
    checks[f"{edit} baked"] = baked_from_the_strokes()
    gp = yield from undone()
    checks[f"undone {edit}"] = stroke_points(gp)
    checks[f"undone {edit} body"] = [body_yz(f) for f in (1, 24, END)]
    return gp


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    height = window.height
    gp = yield from side_view_scene()
    checks["before"] = [body_yz(f) for f in (1, 24, END)]
    # Edit mode; the last third of the points selected; X > Points with the pointer in the view.
    centre = yield from into_edit_mode(gp, region, height)
    checks["mode"] = bpy.context.mode
    drawing = next(f for f in gp.data.layers["Layer"].frames if f.frame_number == 1).drawing
    sel = drawing.attributes.get(".selection") or drawing.attributes.new(".selection", 'BOOLEAN', 'POINT')
    n = len(sel.data)
    sel.data.foreach_set("value", np.arange(n) >= 2 * n // 3)
    gp.data.update_tag()
    yield from G.redrawn()
    yield from G.key("x")  # (the Delete menu, its first item highlighted: Points)
    G.screenshot("delete-menu")
    yield from deleted()
    gp = yield from edited_then_undone(checks, "delete")
    # Every point deleted: the motion cannot use that, keeps its keys, and says why (Info, status bar).
    drawing = next(f for f in gp.data.layers["Layer"].frames if f.frame_number == 1).drawing
    sel = drawing.attributes.get(".selection") or drawing.attributes.new(".selection", 'BOOLEAN', 'POINT')
    sel.data.foreach_set("value", np.ones(len(sel.data), bool))
    gp.data.update_tag()
    yield from G.redrawn()
    yield from G.key("x")
    yield from deleted()
    live_error = lambda: bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"].live_error  # noqa: E731
    yield from G.until(live_error, "Live's message about the deleted stroke")
    checks["all deleted"] = stroke_points(gp)[1]
    checks["all deleted body"] = [body_yz(f) for f in (1, 24, END)]
    checks["all deleted message"] = bpy.data.objects["Rig"].spacetime_sketch.motions["b0-b3"].live_error
    checks["all deleted reports"] = info_editor_reports()
    gp = yield from undone()
    checks["all undone"] = stroke_points(gp)
    yield from G.key("Tab", done=lambda: bpy.context.mode == 'OBJECT', what="object mode")
    # Object mode: Blender's own G (no Live macro there) moves the Grease Pencil object up.
    checks["object mode"] = bpy.context.mode
    keys = U.all_keys(bpy.data.objects["Rig"])
    yield from G.key("g", done=G.modal_running, what="the move (G) started")
    for dy in (60, 120):
        yield from G.xdotool("mousemove", str(centre[0]), str(centre[1] - dy))
        yield from G.redrawn()
        if dy == 60:  # (mid-drag: the object has moved, the motion is not baked until the move is done)
            checks["mid-drag rise"] = gp.matrix_world.translation.z
            mid = U.all_keys(bpy.data.objects["Rig"])  # (read as they are: no frame changed mid-drag)
            checks["mid-drag keys kept"] = mid.keys() == keys.keys() and all(np.array_equal(mid[k], keys[k]) for k in keys)
    yield from G.xdotool("click", "1")
    yield from G.modal_done()
    checks["object rise"] = gp.matrix_world.translation.z
    checks["after object move"] = [body_yz(f) for f in (1, 24, END)]
    checks["object move baked"] = baked_from_the_strokes()
    gp = yield from undone()
    checks["undone object rise"] = gp.matrix_world.translation.z
    checks["undone object move body"] = [body_yz(f) for f in (1, 24, END)]
    if not HAS_ERASER:
        return
    # Draw mode; the pen, Ctrl held, rubs across the stroke's first quarter.
    pen_ready(gp)
    yield from G.redrawn()
    checks["draw mode"] = bpy.context.mode
    first = arc_a()[:10]
    across = G.on_screen(first, region, height)
    yield from G.xdotool("keydown", "ctrl")
    yield from G.redrawn()
    before = stroke_points(gp)
    yield from G.pen(across, done=lambda: not same_points(stroke_points(bpy.data.objects["Stroke"]), before))
    yield from G.xdotool("keyup", "ctrl")
    yield from G.settled()
    gp = yield from edited_then_undone(checks, "erase")


def live_checks():
    return G.checks(LIVE)


def test_deleting_points_from_the_menu_bakes_the_live_motion_again():
    c = live_checks()
    assert c["mode"] == 'EDIT_GREASE_PENCIL', c["mode"]
    points, counts = c["delete"]
    assert counts == [2 * len(arc_a()) // 3], counts  # (Blender deleted the selected third)
    assert c["delete baked"]
    # The body's path now ends where the shorter stroke ends: at the last frame it is on the stroke
    # that is left, and far from where it was.
    assert off(c["after delete"][2], points) < 0.1
    assert np.abs(c["after delete"][2] - c["before"][2]).max() > 1.0
    np.testing.assert_allclose(c["undone delete"][0], arc_a(), atol=1e-5)
    for undone, before in zip(c["undone delete body"], c["before"]):
        np.testing.assert_allclose(undone, before, atol=1e-6)


def test_deleting_every_point_keeps_the_keys_and_says_why():
    c = live_checks()
    assert c["all deleted"] == [], c["all deleted"]
    for kept, before in zip(c["all deleted body"], c["before"]):
        np.testing.assert_allclose(kept, before, atol=1e-6)
    message = c["all deleted message"]
    assert message, "no Live message on the motion"
    assert any("kept its keys" in line and message in line for line in c["all deleted reports"]), c["all deleted reports"]
    np.testing.assert_allclose(c["all undone"][0], arc_a(), atol=1e-5)


def test_moving_the_grease_pencil_object_bakes_the_live_motion_again_and_undo_takes_both_back():
    c = live_checks()
    assert c["object mode"] == 'OBJECT', c["object mode"]
    rise = c["object rise"]
    assert rise > 0.5, rise
    moved = arc_a() + np.array([0.0, 0.0, rise])
    assert c["object move baked"]
    assert max(off(b, moved) for b in c["after object move"]) < 0.1
    assert max(off(b, arc_a()) for b in c["after object move"]) > 0.4
    assert c["mid-drag rise"] > 0.1, c["mid-drag rise"]
    assert c["mid-drag keys kept"]  # (never baked mid-drag)
    assert abs(c["undone object rise"]) < 1e-6
    for undone, before in zip(c["undone object move body"], c["before"]):
        np.testing.assert_allclose(undone, before, atol=1e-6)


def test_the_eraser_bakes_the_live_motion_again_in_one_undo_step():
    if not HAS_ERASER:
        pytest.skip("Debian's Blender 4.3 has no eraser brush (no brush assets)")
    c = live_checks()
    assert c["draw mode"] == 'PAINT_GREASE_PENCIL', c["draw mode"]
    points, counts = c["erase"]
    assert sum(counts) < len(arc_a()), counts  # (points were rubbed out)
    assert c["erase baked"]
    assert np.abs(c["after erase"][0] - c["before"][0]).max() > 1.0  # (its start is not where it was)
    np.testing.assert_allclose(c["undone erase"][0], arc_a(), atol=1e-5)
    for undone, before in zip(c["undone erase body"], c["before"]):
        np.testing.assert_allclose(undone, before, atol=1e-6)
