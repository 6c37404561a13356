"""Keyframed lines of action (one stroke per Grease Pencil keyframe) and the stretch options of
path following, baked in real Blender and checked on Blender's own evaluation of the rig."""

import bpy
import numpy as np

import blender_util as U

CHAIN = ["b0", "b1", "b2", "b3"]


def straight(start, angle, length=6.0, n=13):
    """A straight key line in the plane x = 0 (screen right = +Y, up = +Z)."""
    d = np.array([0.0, np.cos(angle), np.sin(angle)])
    return np.array(start, dtype=float) + np.linspace(0.0, length, n)[:, None] * d


def rig_scene():
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 41
    camera = U.add_camera(orthographic=True)
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2.5, 0), (0, 3, 0), (0, 4, 0)])
    return scene, camera, arm


def bake(scene, gp, arm, **settings):
    assert U.panel_bake(gp, arm, "b0", "b3", **settings) == {'FINISHED'}


def joint_parameters(scene, arm):
    rest = U.evaluated_joints_ws(scene, arm, CHAIN, scene.frame_start)
    seg = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()


def test_key_lines_are_reached_at_their_frames_and_keep_length_between():
    scene, camera, arm = rig_scene()
    s = joint_parameters(scene, arm)
    keys = [straight((0, -4, -2), 0.0), straight((0, 0, -2), 1.2), straight((0, 4, 0), 2.6)]
    # The middle key is drawn from its other end, with 5 of its 13 points: it must be matched anyway.
    keys[1] = keys[1][::-1][::3]
    gp = U.add_key_lines("Keys", keys, [1, 21, 41])
    bake(scene, gp, arm)
    for frame, key in zip([1, 21, 41], [keys[0], keys[1][::-1], keys[2]]):
        key_px = U.to_pixels(scene, camera, key)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(key_px, axis=0), axis=1))])
        want = U.polyline_at(key_px, arc / arc[-1], s)
        got = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame))
        assert np.linalg.norm(got - want, axis=1).max() < 1e-3 * arc[-1], frame
    # Every key is a straight line 6 long: in polar form every in-between keeps the local lengths,
    # so each bone's projected length stays what it is in the keys.
    want_px = np.diff(s) * 6.0 * (scene.render.resolution_x / camera.data.ortho_scale)
    for frame in range(1, 42, 4):
        got = np.linalg.norm(np.diff(U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame)),
                                     axis=0), axis=1)
        np.testing.assert_allclose(got, want_px, rtol=1e-4, err_msg=f"frame {frame}")
    # The line turns smoothly from key to key: no frame turns it by more than a tenth of a turn.
    angles = []
    for frame in range(1, 42):
        j = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame))
        angles.append(np.arctan2(*(j[-1] - j[0])[::-1]))
    assert np.abs(np.diff(np.unwrap(angles))).max() < 0.2 * np.pi


def test_rigid_stretch_keeps_bone_lengths_and_exaggeration_grows_them():
    scene, camera, arm = rig_scene()
    points, delta_time = U.recorded_stroke("arc_steady")  # the pen speeds up along the arc
    gp = U.add_stroke("Stroke", points, delta_time)
    rest = np.array([arm.data.bones[n].length for n in CHAIN])
    bake(scene, gp, arm, stretch=0.0)
    for frame in range(1, 42, 5):
        np.testing.assert_allclose(U.bone_lengths_ws(scene, arm, CHAIN, frame), rest, rtol=1e-5)
    bake(scene, gp, arm, stretch=1.0)
    drawn = np.array([U.bone_lengths_ws(scene, arm, CHAIN, f).sum() for f in range(1, 42, 5)])
    bake(scene, gp, arm, stretch=2.0)
    exaggerated = np.array([U.bone_lengths_ws(scene, arm, CHAIN, f).sum() for f in range(1, 42, 5)])
    ratio = drawn / rest.sum()
    assert np.ptp(ratio) > 0.1  # the drawing does stretch the line
    # Exaggeration 2 squares each segment's stretch: the body stretches more where it stretched.
    assert ((exaggerated - rest.sum()) * (drawn - rest.sum()) >= -1e-6).all()
    assert np.abs(exaggerated - rest.sum()).sum() > np.abs(drawn - rest.sum()).sum()
    bake(scene, gp, arm, stretch=1.0, use_max_stretch=True, max_stretch=1.1)
    for frame in range(1, 42, 5):
        ratios = U.bone_lengths_ws(scene, arm, CHAIN, frame) / rest
        assert (ratios <= 1.1 + 1e-5).all() and (ratios >= 1 / 1.1 - 1e-5).all(), frame


def test_arc_length_timing_keeps_the_body_length():
    scene, camera, arm = rig_scene()
    points, delta_time = U.recorded_stroke("arc_steady")
    gp = U.add_stroke("Stroke", points, delta_time)
    rest = np.array([arm.data.bones[n].length for n in CHAIN])
    bake(scene, gp, arm, timing="arc", behavior="path")
    for frame in range(1, 42, 4):
        # Uniform stretch: each bone's length stays within the chord error of the drawn polyline.
        np.testing.assert_allclose(U.bone_lengths_ws(scene, arm, CHAIN, frame), rest, rtol=0.02)
    bake(scene, gp, arm, timing="pen", behavior="path")
    pen = np.array([U.bone_lengths_ws(scene, arm, CHAIN, f) / rest for f in range(1, 42, 4)])
    assert np.ptp(pen) > 0.1  # the pen's timing does stretch it


def test_even_joints_sit_at_even_fractions_of_the_line():
    scene, camera, arm = rig_scene()  # bones of rest lengths 1, 1.5, 0.5, 1: uneven
    key = straight((0, -4, -1), 0.4)
    gp = U.add_key_lines("Keys", [key], [1])
    bake(scene, gp, arm, lines="keys", joints="even")
    key_px = U.to_pixels(scene, camera, key)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(key_px, axis=0), axis=1))])
    want = U.polyline_at(key_px, arc / arc[-1], np.linspace(0.0, 1.0, 5))
    got = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, 10))
    assert np.linalg.norm(got - want, axis=1).max() < 1e-3 * arc[-1]
    bake(scene, gp, arm, lines="keys", joints="length")
    got = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, 10))
    assert np.linalg.norm(got - want, axis=1).max() > 0.05 * arc[-1]  # by length they sit elsewhere
