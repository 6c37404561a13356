"""In Blender's GUI (issue 14, point 5): Bake All of long motions from the panel shows its progress in
the status bar, and Esc (a real key, xdotool under Xvfb) cancels it with nothing written; left to
run, it bakes every motion in one undo step. So does the panel's Bake of one long motion (solved a
few hundred frames a step): Esc while it solves writes nothing; left to run, its keys are the
one-shot bake's, in one undo step."""

import time

import bpy
import numpy as np

import blender_util as U
import gui_util as G
import sketch_util as S
from gui_util import view3d

LIVE = {"error": None, "checks": {}}
CHAINS = ("a", "b", "c", "d")
FRAMES = (1, 6000)
SINGLE = (1, 40000)  # (motion a's frames for the single Bake: 80 steps)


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


def running(window, name):
    """Whether the add-on's operator `name` (bake, bake_all) is running modal in the window."""
    return any(op.bl_idname.upper().replace("_OT_", ".") == f"SPACETIME_SKETCH.{name.upper()}"
               for op in window.modal_operators)


def live():
    return G.guarded(LIVE, _live())


def _live():
    checks = LIVE["checks"]
    yield from G.ready()
    window, area, region = view3d()
    with G.in_view():
        build()
        bpy.ops.ed.undo_push(message="four motions baked, their strokes redrawn")
    yield from G.park()
    yield from G.redrawn()
    before = keys_now()
    idle = G.screenshot("status-idle")
    # Bake All, then Esc while it runs.
    checks["started"] = G.press("bake_all")
    # (until a first motion is written: Esc then has something to take back)
    yield from G.until(lambda: differing(keys_now(), before) or not running(window, "bake_all"), "a first motion written")
    yield from G.redrawn(1)  # (its status drawn; the bake's steps go on meanwhile)
    checks["running"] = G.screenshot("status-running")
    checks["written before esc"] = differing(keys_now(), before)
    yield from G.key("Escape", done=lambda: not running(window, "bake_all"), what="Bake All cancelled")
    checks["after esc"] = differing(keys_now(), before)
    checks["stored after esc"] = [m.frames for m in U.addon("store").read(bpy.data.objects["Rig"])]
    checks["idle"], checks["status rows"] = idle, window.height
    # Left to run: every motion baked; then one Ctrl+Z takes them all back.
    checks["started again"] = G.press("bake_all")
    yield from G.until(lambda: not running(window, "bake_all"), "Bake All done", must=False)
    checks["after run"] = differing(keys_now(), before)
    yield from G.undo()
    checks["after undo"] = differing(keys_now(), before)
    yield from _single_bake(window, checks)


def _single_bake(window, checks):
    """The panel's Bake of motion a made long: Esc while it solves, then left to run; its keys then
    against the one-shot bake's (the operator called as a script calls it)."""
    arm = bpy.data.objects["Rig"]
    with G.in_view():
        bpy.context.scene.frame_end = SINGLE[1]
        U.addon("operations").set_settings(bpy.context, arm, "a", bake=False, frames=SINGLE)
        arm.spacetime_sketch.active_motion = 0
        bpy.ops.ed.undo_push(message="motion a made long")
    yield from G.redrawn()
    before = keys_now()
    stored = [m.frames for m in U.addon("store").read(arm)]
    idle = G.screenshot("status-idle-single")
    checks["single started"] = G.press("bake")
    yield from G.redrawn(1)  # (its status drawn; the bake's steps go on meanwhile)
    checks["single running"] = G.screenshot("status-running-single")
    checks["single running at esc"] = running(window, "bake")
    yield from G.key("Escape", done=lambda: not running(window, "bake"), what="the Bake cancelled", must=False)
    checks["single running after esc"] = running(window, "bake")
    checks["single after esc"] = differing(keys_now(), before)
    checks["single stored after esc"] = [m.frames for m in U.addon("store").read(arm)] == stored
    checks["single idle"] = idle
    # Left to run: motion a baked over its frames, in one undo step.
    started = time.perf_counter()
    checks["single started again"] = G.press("bake")
    # Two looks at the status bar while it runs: its count must move on (the second one taken once
    # the status bar differs from the first, or the last one before the bake ends).
    shots = []
    yield from G.redrawn(1)
    if running(window, "bake"):
        shots.append(G.screenshot("status-running-single-1"))
        rows = slice(window.height - 24, window.height)
        while running(window, "bake"):
            yield from G.redrawn(1)
            if not running(window, "bake"):
                break
            shot = G.screenshot("status-running-single-2")
            if len(shots) == 1:
                shots.append(shot)
            shots[1] = shot
            if (np.abs(shot[rows].astype(int) - shots[0][rows].astype(int)).max(axis=2) > 40).sum() > 20:
                break
    yield from G.until(lambda: not running(window, "bake"), "the Bake done", must=False)
    checks["single shots while running"] = shots
    checks["single seconds"] = time.perf_counter() - started
    stepped = keys_now()
    checks["single after run"] = differing(stepped, before)
    checks["single frames after run"] = max(float(v[:, 0].max()) for v in stepped.values())
    yield from G.undo()
    checks["single after undo"] = differing(keys_now(), before)
    # The one-shot bake (exec) of the same motion: the same keys to the bit.
    with G.in_view():
        checks["one-shot"] = bpy.ops.spacetime_sketch.bake()
    one_shot = keys_now()
    checks["same as one-shot"] = stepped.keys() == one_shot.keys() and all(
        np.array_equal(stepped[k], one_shot[k]) for k in stepped)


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


def test_a_single_long_bake_shows_its_progress_and_esc_cancels_it():
    c = live_checks()
    assert c["single started"] == {'RUNNING_MODAL'}, c["single started"]
    rows = slice(c["status rows"] - 24, c["status rows"])
    changed = np.abs(c["single running"][rows].astype(int) - c["single idle"][rows].astype(int)).max(axis=2) > 40
    assert changed.sum() > 200, changed.sum()  # (its text: "Bake: 2,500 of 40,000 frames of 'a' solved (Esc ...)")
    assert c["single running at esc"] and not c["single running after esc"]  # (cancelled while it ran)
    assert c["single after esc"] == [], c["single after esc"]
    assert c["single stored after esc"]


def test_left_to_run_a_single_long_bake_writes_the_one_shot_keys_in_one_undo_step():
    c = live_checks()
    print(f"the single Bake of {SINGLE[1]:,} frames took {c['single seconds']:.2f} s in the GUI")
    assert c["single started again"] == {'RUNNING_MODAL'}
    shots = c["single shots while running"]
    assert len(shots) == 2, len(shots)
    rows = slice(c["status rows"] - 24, c["status rows"])
    moved = np.abs(shots[1][rows].astype(int) - shots[0][rows].astype(int)).max(axis=2) > 40
    assert moved.sum() > 20, moved.sum()  # (the status bar's count of frames solved went on)
    assert c["single after run"] == ["a"], c["single after run"]
    assert c["single frames after run"] == SINGLE[1]
    assert c["single after undo"] == [], c["single after undo"]
    assert c["one-shot"] == {'FINISHED'}
    assert c["same as one-shot"]
