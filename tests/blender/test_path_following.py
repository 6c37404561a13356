"""Path following baked in real Blender: Blender's own evaluation of the baked rig is checked
against the sketched line, through the installed extension."""

import os

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R


def test_extension_comes_from_the_installed_zip():
    package = U.addon()
    user = os.path.realpath(os.environ["BLENDER_USER_RESOURCES"])
    assert os.path.realpath(package.__file__).startswith(user)
    import spacetime_sketch_native as native
    assert os.path.realpath(native.__file__).startswith(user), native.__file__
    assert not any(os.path.realpath(p).startswith(os.path.join(U.SOURCE, "addon")) for p in package.__path__)


def arc_points(n=40, width=14.0, height=4.0):
    y = np.linspace(-width / 2, width / 2, n)
    z = height * (1 - (2 * y / width) ** 2) - 2.0
    return np.column_stack([np.zeros(n), y, z])


def build(stroke_points, delta_time, orthographic, bones=4, body=3.0, arm_location=(0, 0, 0), **chain):
    scene = U.new_scene()
    camera = U.add_camera(orthographic=orthographic, location=(20 if orthographic else 32, 0, 0))
    gp = U.add_stroke("Stroke", stroke_points, delta_time)
    heads = [(0.0, body * i / bones, 0.0) for i in range(bones + 1)]
    arm = U.add_chain("Rig", heads, location=arm_location, **chain)
    return scene, camera, gp, arm


def bake_with_operator(scene, gp, arm, from_bone="b0", to_bone="b3", timing="pen", behavior="path"):
    with bpy.context.temp_override(scene=scene):
        return U.panel_bake(gp, arm, from_bone, to_bone, timing=timing, behavior=behavior)


def expected_targets(scene, camera, gp_points, delta_time, chain_rest_ws, t, timing="pen"):
    """The sketched line at time t in pixels, at the joints' parameters: x(s_i, t) = c(w(s_i, t)),
    c the line the bake follows (the C1 curve through the stroke's samples, `followed_line`: pixels
    are a similarity of the view plane, which that curve does not depend on). Also the stroke in
    pixels."""
    import spacetime_sketch_native as native
    u = native.clean_timing(gp_points, delta_time if timing == "pen" else None)[0]
    stroke_px = U.to_pixels(scene, camera, gp_points)
    line_px, line_u, _ = native.followed_line(stroke_px, u)
    rest_px = U.to_pixels(scene, camera, chain_rest_ws)
    b = R.polyline_length(rest_px) / R.polyline_length(line_px)
    seg = np.linalg.norm(np.diff(chain_rest_ws, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    return U.polyline_at(line_px, line_u, (1 - b) * t + b * s), stroke_px, line_px


CASES = {
    "arc-index-ortho": (lambda: (arc_points(), None), True),
    "arc-index-ortho-unconnected": (lambda: (arc_points(), None), True, {"connected": False, "gap": (0.1, 0.05, 0.2)}),
    "arc-index-persp-unconnected": (lambda: (arc_points(), None), False, {"connected": False, "gap": (0.1, 0.05, 0.2)}),
    "arc-index-persp": (lambda: (arc_points(), None), False),
    "arc-pen-ortho": (lambda: U.recorded_stroke("arc_steady"), True),
    "hops-bursty-persp": (lambda: U.recorded_stroke("hops2_bursty"), False),
    "loops-bursty-ortho": (lambda: U.recorded_stroke("loops2_bursty"), True),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_joints_lie_on_the_sketched_line(case):
    make, orthographic, *chain = CASES[case]
    points, delta_time = make()
    scene, camera, gp, arm = build(points, delta_time, orthographic, arm_location=(0.0, 1.0, -1.0), **(chain[0] if chain else {}))
    chain = ["b0", "b1", "b2", "b3"]
    rest_ws = U.evaluated_joints_ws(scene, arm, chain, scene.frame_start)
    assert bake_with_operator(scene, gp, arm) == {'FINISHED'}
    first, last = scene.frame_start, scene.frame_end
    for frame in range(first, last + 1, 3):
        t = (frame - first) / (last - first)
        joints_px = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, chain, frame))
        want_px, stroke_px, line_px = expected_targets(scene, camera, points, delta_time, rest_ws, t)
        line_length = R.polyline_length(stroke_px)
        error = np.linalg.norm(joints_px - want_px, axis=1).max()
        assert error < 1e-3 * line_length, (case, frame, error / line_length)
    # The line followed stays on the sketched stroke (through its samples, bending between them).
    off = R.locate_on_polyline(stroke_px, np.linspace(0, 1, len(stroke_px)), line_px)[0]
    assert off.max() < 2e-3 * line_length, (case, off.max() / line_length)
    # The body travels the stroke: root on its start at the first frame, tip on its end at the last.
    start_px = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, chain, first))
    end_px = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, chain, last))
    assert np.linalg.norm(start_px[0] - stroke_px[0]) < 1e-3 * line_length
    assert np.linalg.norm(end_px[-1] - stroke_px[-1]) < 1e-3 * line_length


def test_bursty_pen_stroke_bakes_smoothly():
    """Real pen timing with bursts and a long first gap: no jumps of the body between frames."""
    points, delta_time = U.recorded_stroke("loops2_bursty")
    scene, camera, gp, arm = build(points, delta_time, True)
    assert bake_with_operator(scene, gp, arm) == {'FINISHED'}
    roots = np.array([U.evaluated_joints_ws(scene, arm, ["b0", "b1", "b2", "b3"], f)[0]
                      for f in range(scene.frame_start, scene.frame_end + 1)])
    assert np.isfinite(roots).all()
    steps = np.linalg.norm(np.diff(roots, axis=0), axis=1)
    # Raw timing would make the body jump: 84 of its 98 samples share their time with another.
    assert steps.max() < 6.0 * np.median(steps), steps


def test_a_stroke_drawn_in_bursts_is_timed_by_arc_length_and_says_so():
    """hops2_bursty: its bursts hold 87% of the drawing's time, so it is timed by arc length, and
    the bake's line says so; loops2_bursty's hold 47%: its pen timing, no such note."""
    for name, bursty in (("hops2_bursty", True), ("loops2_bursty", False)):
        points, delta_time = U.recorded_stroke(name)
        scene, camera, gp, arm = build(points, delta_time, True)
        summary = U.bake(stroke=gp.name, armature=arm.name, from_bone="b0", to_bone="b3")
        said = [n for n in summary.notes if "bursts" in n]
        if bursty:
            assert summary.timing == "arc length timing", summary.timing
            assert said and said[0].startswith("timed by arc length: the pen's times came in bursts (87%"), summary.notes
            assert said[0] in summary.line()
            assert summary.timing_notice.startswith("Timed by arc length"), summary.timing_notice
        else:
            assert summary.timing == "pen timing" and not said and not summary.timing_notice, (summary.timing, summary.notes)


def test_keys_elsewhere_survive_and_a_second_bake_is_identical():
    scene, camera, gp, arm = build(arc_points(), None, True)
    # Keys the bake must keep: another bone's channels, the object's, a chain bone's outside the range.
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='POSE')
    bpy.ops.object.mode_set(mode='OBJECT')
    arm.keyframe_insert("location", frame=5)
    arm.pose.bones["b3"].location = (0.1, 0.2, 0.3)
    arm.pose.bones["b3"].keyframe_insert("location", frame=7)
    arm.pose.bones["b0"].rotation_mode = 'QUATERNION'
    arm.pose.bones["b0"].keyframe_insert("rotation_quaternion", frame=80)
    arm.pose.bones["b0"].keyframe_insert("rotation_quaternion", frame=3)  # inside: replaced
    before = U.all_keys(arm)
    assert bake_with_operator(scene, gp, arm, to_bone="b2") == {'FINISHED'}
    after = U.all_keys(arm)
    for key in [("location", 0), ('pose.bones["b3"].location', 1)]:
        np.testing.assert_array_equal(after[key], before[key])
    q0 = after[('pose.bones["b0"].rotation_quaternion', 0)]
    assert 80.0 in q0[:, 0] and len(q0) == (scene.frame_end - scene.frame_start + 1) + 1
    assert ('pose.bones["b3"].rotation_quaternion', 0) not in after  # b3 is outside the chain b0..b2
    assert bake_with_operator(scene, gp, arm, to_bone="b2") == {'FINISHED'}
    again = U.all_keys(arm)
    assert again.keys() == after.keys()
    for key in after:
        np.testing.assert_array_equal(again[key], after[key])


def test_quaternions_are_continuous_and_groups_per_bone():
    scene, camera, gp, arm = build(U.recorded_stroke("loops2_steady")[0], None, True)
    assert bake_with_operator(scene, gp, arm) == {'FINISHED'}
    keys = U.all_keys(arm)
    for bone in ("b0", "b1", "b2", "b3"):
        q = np.column_stack([keys[(f'pose.bones["{bone}"].rotation_quaternion', k)][:, 1] for k in range(4)])
        assert (np.sum(q[1:] * q[:-1], axis=1) > 0).all(), bone
    fcurves = bpy.data.actions[0].layers[0].strips[0].channelbags[0].fcurves if bpy.app.version >= (4, 4, 0) \
        else bpy.data.actions[0].fcurves
    for fc in fcurves:
        assert fc.group is not None and fc.data_path.startswith(f'pose.bones["{fc.group.name}"]')


def test_operator_is_one_undo_step_and_reports_errors():
    assert 'UNDO' in U.addon("ops").SPACETIME_SKETCH_OT_bake.bl_options
    scene, camera, gp, arm = build(arc_points(), None, True)
    with pytest.raises(RuntimeError, match="no bone named 'nope'"):
        bake_with_operator(scene, gp, arm, to_bone="nope")
    assert arm.animation_data is None  # nothing written


def test_a_free_bone_with_location_keys_of_its_own_stays_on_the_line():
    """An unconnected middle bone the animator had moved (location keys in the range): the bake keys its
    location too, so Blender's joints are the solved ones, not pulled off by the old keys."""
    scene, camera, gp, arm = build(arc_points(), None, True, connected=False)
    b1 = arm.pose.bones["b1"]
    for frame, x in ((10, 0.3), (30, -0.2)):
        b1.location = (x, 0.0, 0.1)
        b1.keyframe_insert("location", frame=frame)
    summary = U.bake(stroke=gp.name, armature=arm.name, from_bone="b0", to_bone="b3",
                                                       behavior="path")
    chain = ["b0", "b1", "b2", "b3"]
    assert [j for j in summary.joint_bones] == [(n, "head") for n in chain] + [("b3", "tail")]
    for frame in (5, 10, 20, 30, 40):
        scene.frame_set(frame)
        got = np.array([arm.pose.bones[n].head for n in chain] + [arm.pose.bones["b3"].tail])
        np.testing.assert_allclose(got, summary.joints_as[frame - scene.frame_start], atol=1e-5 * 3.0)


@pytest.mark.parametrize("orthographic", [True, False])
def test_an_armature_object_that_moves_and_turns_still_lies_on_the_line(orthographic):
    """The armature object is animated (location and rotation keys over the range): the solve reads its
    transform at every frame, so Blender's joints still project onto the sketched line."""
    points = arc_points()
    scene, camera, gp, arm = build(points, None, orthographic)
    for frame, location, angle in ((scene.frame_start, (0.0, -2.0, 0.5), 0.0),
                                   (scene.frame_end, (1.5, 2.0, -0.5), 0.6)):
        arm.location, arm.rotation_euler = location, (angle, 0.2 * angle, 0.0)
        arm.keyframe_insert("location", frame=frame)
        arm.keyframe_insert("rotation_euler", frame=frame)
    summary = U.bake(stroke=gp.name, armature=arm.name, from_bone="b0", to_bone="b3",
                                                       timing="index", behavior="path")
    chain = ["b0", "b1", "b2", "b3"]
    stroke_px = U.to_pixels(scene, camera, points)
    line_length = np.linalg.norm(np.diff(stroke_px, axis=0), axis=1).sum()
    moved = []
    for frame in range(scene.frame_start, scene.frame_end + 1, 5):
        joints_ws = U.evaluated_joints_ws(scene, arm, chain, frame)
        moved.append(np.array(arm.matrix_world.translation))
        got_as = np.array([arm.pose.bones[n].head for n in chain] + [arm.pose.bones["b3"].tail])
        np.testing.assert_allclose(got_as, summary.joints_as[frame - scene.frame_start], atol=1e-5 * 3.0)
        # On the stroke as the camera sees it: each joint's distance to the stroke's polyline.
        joints_px = U.to_pixels(scene, camera, joints_ws)
        for p in joints_px:
            d = np.min([np.linalg.norm(np.cross(b - a, p - a)) / max(np.linalg.norm(b - a), 1e-12)
                        if 0 <= np.dot(p - a, b - a) <= np.dot(b - a, b - a) else
                        min(np.linalg.norm(p - a), np.linalg.norm(p - b))
                        for a, b in zip(stroke_px[:-1], stroke_px[1:])])
            assert d < 1e-3 * line_length, (frame, d / line_length)
    assert np.linalg.norm(moved[-1] - moved[0]) > 1.0  # the object did move
