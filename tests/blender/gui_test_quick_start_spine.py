"""In Blender's GUI (issue 20, point 1): Quick Start on a fresh Rigify Wolf metarig, as Rigify adds
it (every bone selected in pose mode, a face bone active), pressed by a real click (xdotool under
Xvfb) on the panel's Quick Start button, found on screen (the rows of the sidebar that change when
the panel is drawn without it). The motion it makes runs along the spine, from the tail's tip to the
head, and the Info editor has the report saying which line it took and how to pick another.

live() runs first, with Blender's event loop; every step waits on Blender's state (the sidebar drawn
again, the motion made), never a fixed time."""

import collections
import traceback

import bpy

import gui_util as G
import rig_util as R
from gui_util import crop, in_view, park, screenshot, to_screen, view3d

LIVE = {"error": None, "checks": {}}
PANEL = "SPACETIME_SKETCH_PT_bake"
QUICK = "spacetime_sketch.quick_start"
SPINE = ("spine", "spine.011")  # the Wolf metarig's tail tip and head (test_quick_start_rigs.py)


class _Recorder(G.LayoutRecorder):
    """The panel drawn as it is, or without the operators in `drop` (to find a button on screen)."""

    drop = set()

    def _skip(self, name, args):
        return name == "operator" and bool(args) and args[0] in _Recorder.drop


def build():
    """No objects (not U.new_scene(): the window's screen must stay), no camera; the Wolf metarig added
    by Rigify's own operator in the 3D view, then pose mode: every bone selected, as it comes."""
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 120
    scene.frame_set(1)
    scene.camera = None
    R.enable_rigify()
    with in_view():
        assert bpy.ops.object.armature_wolf_metarig_add() == {'FINISHED'}
        arm = bpy.context.active_object
        assert bpy.ops.object.mode_set(mode='POSE') == {'FINISHED'}
        bpy.ops.view3d.view_axis(type='RIGHT')
        bpy.ops.view3d.view_selected()
    return arm


def live():
    calls, errors, seen = collections.Counter(), [], collections.defaultdict(list)
    cls = getattr(bpy.types, PANEL)
    draw = cls.draw
    cls.draw = G.recorded_draw(PANEL, draw, calls, errors, seen, _Recorder)
    system = bpy.context.preferences.system
    overlap = system.use_region_overlap
    system.use_region_overlap = False  # the sidebar opaque: its pixels are the panel's alone
    try:
        yield from _live(calls)
    except Exception:
        LIVE["error"] = traceback.format_exc()
        print(LIVE["error"])
    finally:
        cls.draw = draw
        system.use_region_overlap = overlap
        LIVE["checks"]["draw errors"] = list(errors)


def _live(calls):
    checks = LIVE["checks"]
    bar = yield from G.open_sidebar()
    _, area, _ = view3d()

    def settle():
        """The sidebar drawn as it is now (the panel seen drawn, then the window drawn again)."""
        calls.clear()
        area.tag_redraw()
        yield from G.until(lambda: calls[PANEL] > 0, "the sidebar drawn again")
        yield from G.redrawn()

    arm = build()
    yield from park()
    yield from settle()
    checks["before"] = {"mode": bpy.context.mode, "bones": len(arm.pose.bones),
                        "selected": len(bpy.context.selected_pose_bones or []),
                        "active": bpy.context.active_pose_bone.name if bpy.context.active_pose_bone else None,
                        "motions": len(arm.spacetime_sketch.motions)}
    # The button on screen: the sidebar's rows that change when the panel is drawn without it.
    shown = crop(screenshot("quick-start-shown"), bar)
    _Recorder.drop.add(QUICK)
    try:
        yield from settle()
        hidden = crop(screenshot("quick-start-hidden"), bar)
    finally:
        _Recorder.drop.clear()
    yield from settle()
    rows = (shown[:, :-40] != hidden[:, :-40]).any(axis=(1, 2)).nonzero()[0]  # (tabs, scroll bar left out)
    assert len(rows), "the Quick Start button is not drawn"
    checks["button rows"] = (int(rows[0]), int(rows[-1]))
    height = bpy.context.window_manager.windows[0].height
    x, y = to_screen(bar, bar.width // 2, int(rows[0]) + 12, height)
    motions = arm.spacetime_sketch.motions
    yield from G.click(x, y)
    yield from G.until(lambda: len(motions) > 0, "Quick Start's motion made by the click")
    yield from G.until(lambda: bpy.context.mode == 'PAINT_GREASE_PENCIL', "draw mode after Quick Start")
    yield from park()
    yield from settle()
    screenshot("quick-start-clicked")
    item = motions[0]
    checks["motion"] = (item.name, item.from_bone, item.to_bone, item.live)
    checks["mode"] = bpy.context.mode
    from gui_test_first_minutes import info_editor_reports
    checks["reports"] = info_editor_reports()


def live_checks():
    return G.checks(LIVE)


def test_the_fresh_metarig_comes_with_every_bone_selected_and_a_face_bone_active():
    c = live_checks()
    before = c["before"]
    assert before["mode"] == 'POSE' and before["motions"] == 0, before
    assert before["selected"] == before["bones"] == 190, before  # (what was seen: Quick Start refused)
    assert before["active"] == "brow.T.R.003", before


def test_a_real_click_on_quick_start_makes_the_motion_along_the_spine():
    c = live_checks()
    assert c["draw errors"] == [], c["draw errors"]
    assert c["motion"] == ("spine-spine.011", *SPINE, True), c["motion"]
    assert c["mode"] == 'PAINT_GREASE_PENCIL', c["mode"]


def test_the_report_says_which_line_and_how_to_pick_another():
    c = live_checks()
    lines = [line for line in c["reports"] if "Quick Start:" in line]
    assert len(lines) == 1, c["reports"]
    assert ("body line spine to spine.011 (the metarig's spine, from the tail's tip to the head; to pick another "
            "line, select its two end bones in pose mode and press Quick Start again)") in lines[0], lines[0]
