"""In Blender's GUI (issue 14, point 5): Bake All of long motions from the panel shows its progress in
the status bar, and Esc (a real key, xdotool under Xvfb) cancels it with nothing written; left to
run, it bakes every motion in one undo step."""

import bpy
import numpy as np

import blender_util as U
import gui_util as G
import sketch_util as S
from gui_util import view3d

LIVE = {"error": None, "checks": {}}
CHAINS = ("a", "b", "c", "d")
FRAMES = (1, 6000)


def build():
    arm = S.chains_rig(CHAINS, FRAMES, fresh_scene=False)
    U.addon("operations").rebake_all(bpy.context, [arm])
    S.redraw_chains(CHAINS)  # (a bake now writes other keys)
    bpy.ops.object.select_all(action='DESELECT')
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    return arm


def keys_now():
    return U.all_keys(bpy.data.objects["Rig"])


def differing(a, b):
    return sorted({k[0].split('"')[1][0] for k in a if not np.array_equal(a[k], b[k])})


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.dismiss_splash()
    window, area, region = view3d()
    with G.in_view():
        build()
        bpy.ops.ed.undo_push(message="four motions baked, their strokes redrawn")
    yield from G.park()
    yield 1.0
    before = keys_now()
    idle = G.screenshot("status-idle")
    # Bake All, then Esc while it runs.
    checks["started"] = G.press("bake_all")
    for _ in range(300):  # (until a first motion is written: Esc then has something to take back)
        yield 0.01
        if differing(keys_now(), before):
            break
    checks["running"] = G.screenshot("status-running")
    checks["written before esc"] = differing(keys_now(), before)
    yield from G.xdotool("key", "Escape")
    yield 1.0
    checks["after esc"] = differing(keys_now(), before)
    checks["stored after esc"] = [m.frames for m in U.addon("store").read(bpy.data.objects["Rig"])]
    checks["idle"], checks["status rows"] = idle, window.height
    # Left to run: every motion baked; then one Ctrl+Z takes them all back.
    checks["started again"] = G.press("bake_all")
    for _ in range(200):
        yield 0.1
        if not any("BAKE_ALL" in op.bl_idname.upper() for op in window.modal_operators):
            break
    checks["after run"] = differing(keys_now(), before)
    yield from G.xdotool("key", "ctrl+z")
    yield 1.5
    checks["after undo"] = differing(keys_now(), before)


def live_checks():
    return G.checks(LIVE)


def test_bake_all_shows_its_progress_in_the_status_bar():
    c = live_checks()
    assert c["started"] == {'RUNNING_MODAL'}, c["started"]
    rows = slice(c["status rows"] - 24, c["status rows"])  # (the status bar: the window's bottom row)
    changed = np.abs(c["running"][rows].astype(int) - c["idle"][rows].astype(int)).max(axis=2) > 40
    assert changed.sum() > 200, changed.sum()  # (its text: "Bake All: 0 of 4 motions ... (Esc to cancel)")


def test_esc_cancels_bake_all_with_nothing_written():
    c = live_checks()
    assert 0 < len(c["written before esc"]) < len(CHAINS), c["written before esc"]  # (cancelled half-way)
    assert c["after esc"] == [], c["after esc"]


def test_left_to_run_bake_all_bakes_every_motion_in_one_undo_step():
    c = live_checks()
    assert c["started again"] == {'RUNNING_MODAL'}
    assert c["after run"] == list(CHAINS), c["after run"]
    assert c["after undo"] == [], c["after undo"]
