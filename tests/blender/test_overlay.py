"""The line in the viewport (issue 14, point 3), headless in both Blenders: what the overlay draws,
in world space, from a motion's bake. The pixels are checked in gui_test_overlay.py."""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
import sketch_util as S

overlay = U.addon("overlay")


def baked_recording(name):
    """A 4-bone chain baked along a recorded pen stroke (its own timing), frames 1-120, through an
    orthographic camera. Returns the BakeSummary."""
    points, delta_time = U.recorded_stroke(name)
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 120
    U.add_camera(orthographic=True)
    U.add_stroke("Stroke", points, delta_time)
    U.add_chain("Rig", [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0), (0, 1.2, 0)])
    return U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")


@pytest.mark.parametrize("camera", ["orthographic", "perspective"])
def test_the_line_drawn_is_the_line_of_action_seen_through_the_camera_and_on_the_rig(camera):
    scene, cam, arm, summary = S.build(camera=camera)
    shown = overlay.shown("Rig", S.MOTION)
    assert shown is not None and shown.frames == tuple(summary.frames)
    first = summary.frames[0]
    ortho = cam.data.type == 'ORTHO'
    for frame in (first, 14, 27, summary.frames[1]):  # (the motion: frames 1-41)
        line_ws = shown.at(frame)
        # Through the bake's camera it is the line the body is matched to (the core's targets)...
        evaluation = R.evaluate_frames(scene, arm, cam, [frame])
        seen = R.to_view_plane(evaluation["world_from_camera"][0], line_ws, ortho)
        np.testing.assert_allclose(seen, summary.targets_vp[frame - first], atol=1e-6)
        # ... and it lies on the rig: at each solved joint's depth, so on the joint where it is reached.
        joints_ws = U.evaluated_joints_ws(scene, arm, S.CHAIN, frame)
        assert np.linalg.norm(line_ws - joints_ws, axis=1).max() < 1e-3 * R.polyline_length(joints_ws)


def test_the_path_has_a_tick_per_frame_coloured_by_behaviour_with_contacts_and_keys():
    summary = baked_recording("hops2_steady")
    shown = overlay.shown("Rig", "b0-b3")
    count = summary.frames[1] - summary.frames[0] + 1
    assert shown.centre_ws.shape == (count, 3) and len(shown.behaviours) == count
    assert "bounce" in shown.behaviours
    for part in summary.parts:  # each frame of a part drawn in its behaviour's colour
        a, b = (int(np.ceil(part["frames"][0])), int(np.floor(part["frames"][1])))
        assert {shown.behaviours[f - summary.frames[0]] for f in range(a, b + 1)} == {part["behavior"]}, part
    assert shown.contacts == [float(c["frame"]) for c in summary.contacts] and len(shown.contacts) >= 2
    # The ticks are the line's centre of mass at each frame.
    for frame in (10, 40, 80):
        line = shown.at(frame)
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        centre = ((line[1:] + line[:-1]) * 0.5 * seg[:, None]).sum(axis=0) / seg.sum()
        np.testing.assert_allclose(shown.centre_ws[frame - summary.frames[0]], centre, atol=1e-9)
    # An over-sketched key: its frame and interval are kept for drawing.
    S.draw("Sketch", "Over", 60, S.hump(y0=-1.0, y1=1.0, z=0.5, height=0.4))
    resolved = U.addon("operations").add_key(bpy.context, bpy.data.objects["Rig"], "b0-b3", "Sketch", "Over", 60,
                                            interval=(50, 70)).sketched_keys
    assert overlay.shown("Rig", "b0-b3").keys == [(60.0, 50.0, 70.0)] == [
        (k["frame"], *k["interval"]) for k in resolved]


def test_a_waves_window_is_kept_for_drawing_and_a_muted_wave_is_not():
    scene, cam, arm, summary = S.build()
    y = np.linspace(-4.0, 4.0, 241)
    S.draw("Sketch", "Wave", S.FIRST, np.column_stack([np.zeros_like(y), y, 6.0 + 0.7 * np.sin(np.pi * (y + 4.0) / 2.0)]))
    operations = U.addon("operations")
    operations.add_wave(bpy.context, arm, S.MOTION, "Sketch", "Wave", S.FIRST, cycles=1.0, interval=(10, 30))
    assert overlay.shown("Rig", S.MOTION).waves == [(10.0, 30.0)]
    operations.edit_layer(bpy.context, arm, S.MOTION, "Wave", mute=True)
    assert overlay.shown("Rig", S.MOTION).waves == []


def test_a_removed_motion_is_no_longer_drawn_and_background_mode_has_no_handler():
    S.build()
    assert overlay.shown("Rig", S.MOTION) is not None
    U.addon("operations").remove_motion(bpy.data.objects["Rig"], S.MOTION)
    assert overlay.shown("Rig", S.MOTION) is None
    assert not overlay.active()  # (no 3D view to draw in)


def test_lift_puts_view_plane_points_back_at_their_depth():
    rng = np.random.default_rng(3)
    wc = np.eye(4)[None].repeat(2, axis=0)
    wc[1, :3, 3] = (1.0, -2.0, 5.0)
    wa = np.eye(4)[None].repeat(2, axis=0)
    joints_as = rng.uniform(-1, 1, (2, 5, 3)) + np.array([0.0, 0.0, -8.0])
    for ortho in (False, True):
        joints_ws = joints_as + wa[:, None, :3, 3]
        cs = joints_ws - wc[:, None, :3, 3]
        vp = cs[:, :, :2] if ortho else cs[:, :, :2] / -cs[:, :, 2:3]
        np.testing.assert_allclose(overlay.lift(vp, joints_as, wa, wc, ortho), joints_ws, atol=1e-12)


def test_a_file_opened_shows_its_motions_solved_again_with_nothing_written():
    """(a motion not baked in this session: solved once for the overlay, writing nothing)"""
    import os
    scene, cam, arm, summary = S.build()
    baked = overlay.shown("Rig", S.MOTION)
    path = os.path.join(U.tmp_dir(), "overlay-reopened.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert overlay.shown("Rig", S.MOTION) is None  # (a load forgets what was drawn)
    arm = bpy.data.objects["Rig"]
    keys, stored = U.all_keys(arm), arm.spacetime_sketch.motions[S.MOTION].live_strokes
    assert overlay.fill() == [("Rig", S.MOTION)]
    shown = overlay.shown("Rig", S.MOTION)
    assert shown is not None and shown.frames == baked.frames and shown.behaviours == baked.behaviours
    np.testing.assert_allclose(shown.line_ws, baked.line_ws, atol=1e-9)
    np.testing.assert_allclose(shown.centre_ws, baked.centre_ws, atol=1e-9)
    assert (shown.contacts, shown.keys, shown.waves) == (baked.contacts, baked.keys, baked.waves)
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[k], keys[k]) for k in keys)
    assert arm.spacetime_sketch.motions[S.MOTION].live_strokes == stored
    assert overlay.fill() == []  # (once: it has it now)
    scene = bpy.context.scene
    scene.spacetime_sketch.show_line = False  # (off: nothing solved)
    overlay.forget()
    assert overlay.fill() == []


def test_each_loop_is_marked_where_the_line_enters_and_leaves_it():
    summary = baked_recording("loops2_steady")
    shown = overlay.shown("Rig", "b0-b3")
    assert summary.loops == 2 and len(shown.loops) == 2, (summary.loops, shown.loops)
    assert shown.loops == [tuple(map(float, f)) for f in summary.loop_frames]
    rolls = [p["frames"] for p in summary.parts if p["behavior"] == "roll"]
    assert len(rolls) == 2 and "roll" in shown.behaviours
    for (enter, leave), (first, last) in zip(shown.loops, rolls):
        # Entered and left in order, within the roll of that loop (a roll's part is its loop and the
        # turn the body makes around it).
        assert first - 1.0 <= enter < leave <= last + 1.0, (enter, leave, first, last)


def test_after_undo_or_redo_the_overlay_draws_the_bake_the_motion_holds():
    """(issue 20, point 2: undo and redo bring back the token of the bake the motion's keys are, as
    they do here by hand; the overlay draws that bake, and nothing for a motion with no bake)"""
    scene, cam, arm, summary = S.build()
    item = arm.spacetime_sketch.motions[S.MOTION]
    first_token, first = item.baked, overlay.shown("Rig", S.MOTION)
    assert first_token and first is not None
    bpy.data.objects["Stroke"].location.z += 2.0  # (the stroke moved up: a bake of its own)
    bpy.context.view_layer.update()
    U.addon("operations").rebake(bpy.context, arm, S.MOTION)
    second_token, second = item.baked, overlay.shown("Rig", S.MOTION)
    assert second_token != first_token and second is not first
    assert second.centre_ws[:, 2].mean() > first.centre_ws[:, 2].mean() + 1.0  # (the path drawn is the new one)
    item.baked = first_token  # (Ctrl+Z)
    assert overlay.shown("Rig", S.MOTION) is first
    item.baked = second_token  # (redo)
    assert overlay.shown("Rig", S.MOTION) is second
    item.baked = ""  # (undone back to before the first bake: no keys, nothing drawn)
    assert overlay.shown("Rig", S.MOTION) is None and overlay.fill() == []
    # A bake the overlay kept nothing of (another session's token) is solved once for it.
    item.baked = "another session's bake"
    assert overlay.shown("Rig", S.MOTION) is None
    assert overlay.fill() == [("Rig", S.MOTION)]
    np.testing.assert_allclose(overlay.shown("Rig", S.MOTION).line_ws, second.line_ws, atol=1e-9)


def test_a_bake_all_cancelled_puts_back_the_tokens_its_keys_go_with():
    scene, cam, arm, summary = S.build()
    item = arm.spacetime_sketch.motions[S.MOTION]
    def stamps():
        return item.live_strokes, item.baked, tuple(item.baked_frames), item.baked_notice
    before, shown = stamps(), overlay.shown("Rig", S.MOTION)
    snapshot = U.addon("transaction").Snapshot([arm])
    scene.frame_end += 20  # (a bake over other frames)
    U.addon("operations").set_settings(bpy.context, arm, S.MOTION, range_mode="scene")
    assert stamps()[1] != before[1] and stamps()[2] != before[2]
    snapshot.restore()
    assert stamps() == before and overlay.shown("Rig", S.MOTION) is shown
