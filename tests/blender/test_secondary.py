"""Secondary lines (issue 13, point 3; paper Sec. 5.4) in real Blender through the installed extension.

The rig of test_moving_parent: a chain b0..b3 baked along the arc (seen by the main camera from +X)
and a branch w0, w1 hanging off b1 (a wing). The wing's key lines are drawn on their own Grease
Pencil layer and seen through a camera of their own ("Side", perspective, from another angle). The
secondary line is a layer of the main motion, baked with it: at each of its keys' frames Blender's
evaluation puts the wing on its stroke as the Side camera sees it (within 1e-3 of the stroke's
length on screen) while the body flies on; the main line's keys are the same, bit for bit, as
without it; looping every P frames, the wing's own channels repeat every P frames; a wing sharing
bones with the main line is refused until told which line wins.
"""

import json
import os

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from sketch_util import FIRST, LAST, MOTION, distance_to_polyline, draw, ops, straight
from test_moving_parent import branch_joints, rig_with_branch
from test_panel_selection import pose_mode_with

KEY_FRAMES = (FIRST, 21, LAST)
WING_KEYS = [straight((0.5, -2.0, 4.0), 1.0, length=2.0), straight((0.0, 0.5, 5.0), 0.1, length=2.0),
             straight((-0.5, 3.0, 3.0), -0.7, length=2.0)]


def side_camera():
    cam = U.add_camera("Side", orthographic=False, location=(14.0, -9.0, 7.0), rotation=(1.15, 0.0, 0.99))
    bpy.context.scene.camera = bpy.data.objects["Camera"]  # (the motion's camera stays the main one)
    return cam


def with_wing(frames=KEY_FRAMES, keys=WING_KEYS):
    scene, arm = rig_with_branch()
    side = side_camera()
    for frame, line in zip(frames, keys):
        draw("Wing", "Flap", frame, line)
    return scene, arm, side


def main_keys(arm):
    return {c: v for c, v in U.all_keys(arm).items() if R.bone_of(c[0]) in ("b0", "b1", "b2", "b3")}


def test_a_secondary_line_lies_on_its_strokes_as_its_camera_sees_them_and_leaves_the_main_line_alone():
    scene, arm, side = with_wing()
    before = main_keys(arm)
    summary = ops().add_secondary(bpy.context, arm, MOTION, "w0", "w1", "Wing", "Flap", camera="Side")
    assert any("baked the secondary line w0..w1" in n for n in summary.notes), summary.notes
    after = main_keys(arm)
    assert after.keys() == before.keys() and all(np.array_equal(after[c], before[c]) for c in before)
    world_from_side = R.camera_matrix(side)
    for frame, line in zip(KEY_FRAMES, WING_KEYS):
        scene.frame_set(frame)
        m = arm.matrix_world
        p = arm.pose.bones
        joints_ws = np.array([m @ p["w0"].head, m @ p["w1"].head, m @ p["w1"].tail])
        joints_vp = R.to_view_plane(world_from_side, joints_ws, orthographic=False)
        line_vp = R.to_view_plane(world_from_side, line, orthographic=False)
        length = R.polyline_length(line_vp)
        ends = line_vp[[0, -1]]
        assert np.abs(joints_vp[[0, -1]] - ends).max() < 1e-3 * length, (frame, joints_vp, ends)
    # The wing really travels with the body, and the stored layer says what it is.
    assert np.linalg.norm(branch_joints(scene, arm, FIRST)[0] - branch_joints(scene, arm, LAST)[0]) > 1.0
    layer = U.addon("store").read_motion(arm, MOTION).layers[-1]
    assert layer.kind == "secondary" and (layer.secondary.from_bone, layer.secondary.camera) == ("w0", "Side")


def test_a_looping_secondary_line_repeats_every_period():
    """A flap on a body that stays in its place (its key lines are repeated as drawn, in their
    camera's view: on a body that travels they stay where they were drawn)."""
    scene, arm = rig_with_branch(bake_main=False)
    U.add_stroke("Still", straight((0, -2, 0), 0.3))
    U.bake(stroke="Still", armature="Rig", from_bone="b0", to_bone="b3", lines="keys")
    side_camera()
    for frame, line in zip((FIRST, 6, 11), WING_KEYS):
        draw("Wing", "Flap", frame, line)
    ops().add_secondary(bpy.context, arm, MOTION, "w0", "w1", "Wing", "Flap", camera="Side", loop=15.0)
    curves = [fc for fc in R.fcurves(arm) if R.bone_of(fc.data_path) in ("w0", "w1")
              and fc.data_path.endswith("rotation_quaternion")]
    assert curves
    for fc in curves:
        values = np.array([fc.evaluate(f) for f in range(FIRST, LAST + 1)])
        np.testing.assert_allclose(values[:-15], values[15:], atol=1e-5, err_msg=fc.data_path)


def test_a_flap_that_follows_the_body_loops_with_it_as_it_flies():
    """Follow Body: key lines drawn relative to what the line hangs from (b1, flying along the arc)
    travel with it. Seen through the main camera (the wing and the body in its view plane): at each
    key the wing lies on its stroke; at every frame it stays on b1 (w0's head where b1 carries it);
    in b1's frame it repeats every period although the body has moved on."""
    scene, arm = rig_with_branch()

    def frame_of_b1(f):  # b1's head and direction angle in the view plane (world y, z), and w0's head
        scene.frame_set(f)
        m, p = arm.matrix_world, arm.pose.bones
        head, tail = (np.array(m @ v)[1:] for v in (p["b1"].head, p["b1"].tail))
        d = tail - head
        return head, np.arctan2(d[1], d[0]), np.array(m @ p["w0"].head)[1:]

    def turn(phi):
        return np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    patterns = [np.column_stack([np.zeros(12), np.linspace(0.0, 2.0 * np.cos(a), 12), np.linspace(0.0, 2.0 * np.sin(a), 12)])
                for a in (1.2, 1.9, 1.4)]  # (y, z) directions relative to b1, as angles from it
    drawn = []
    for frame, pattern in zip((FIRST, 6, 11), patterns):
        _, phi, root = frame_of_b1(frame)
        yz = root + pattern[:, 1:] @ turn(phi).T
        line = np.column_stack([np.zeros(len(yz)), yz])
        draw("Wing", "Flap", frame, line)
        drawn.append((frame, yz))
    rest = {f: frame_of_b1(f) for f in range(FIRST, LAST + 1)}
    ops().add_secondary(bpy.context, arm, MOTION, "w0", "w1", "Wing", "Flap", loop=15.0, follow_body=True)
    assert np.linalg.norm(rest[FIRST][0] - rest[LAST][0]) > 2.0  # (the body flies)

    def wing(f):  # the wing's joints, world (y, z), and from its root turned as b1 is (b1 stretches)
        scene.frame_set(f)
        m, p = arm.matrix_world, arm.pose.bones
        yz = np.array([np.array(m @ v)[1:] for v in (p["w0"].head, p["w1"].head, p["w1"].tail)])
        _, phi, _ = rest[f]
        return yz, (yz - yz[0]) @ turn(phi)
    for frame, line in drawn:
        assert distance_to_polyline(wing(frame)[0], line).max() < 1e-3 * 2.0, frame
    for f in range(FIRST, LAST + 1):
        assert np.linalg.norm(wing(f)[0][0] - rest[f][2]) < 1e-3, f  # w0 stays where b1 carries it
        if f + 15 <= LAST:
            np.testing.assert_allclose(wing(f)[1], wing(f + 15)[1], atol=2e-3, err_msg=str(f))


def test_a_secondary_line_sharing_bones_is_refused_until_told_who_wins():
    scene, arm, side = with_wing()
    keys = U.all_keys(arm)
    with pytest.raises(U.addon("errors").BakeError) as info:
        ops().add_secondary(bpy.context, arm, MOTION, "b2", "b3", "Wing", "Flap", camera="Side")
    text = str(info.value)
    assert "\n" not in text and "shares the bones b2, b3" in text and "--wins main|secondary" in text, text
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)
    assert len(U.addon("store").read_motion(arm, MOTION).layers) == 1
    # Told: the secondary line keys b2 and b3.
    ops().add_secondary(bpy.context, arm, MOTION, "b2", "b3", "Wing", "Flap", camera="Side", wins="secondary")
    assert not np.array_equal(U.all_keys(arm)[('pose.bones["b3"].rotation_quaternion', 0)],
                              keys[('pose.bones["b3"].rotation_quaternion', 0)])


def test_add_secondary_on_the_command_line():
    scene, arm, side = with_wing()
    shot = os.path.join(U.tmp_dir(), f"secondary-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    out = shot.replace(".blend", "-out.blend")
    r = U.run_command(shot, "add-secondary", "--armature", "Rig", "--motion", MOTION, "--chain", "w0:w1", "--stroke",
                      "Wing", "--layer", "Flap", "--camera", "Side", "--loop", "45", "--output", out)
    assert r.returncode == 0, (r.stdout, r.stderr)
    listed = U.run_command(out, "list", "--json")
    layers = json.loads(listed.stdout[listed.stdout.index("{"):listed.stdout.rindex("}") + 1])["motions"][0]["layers"]
    assert layers[-1]["kind"] == "secondary" and layers[-1]["secondary"] == \
        {"from": "w0", "to": "w1", "camera": "Side", "loop": 45.0, "wins": None, "mirror": False, "continues": False, "follow_body": False}
    bad = U.run_command(shot, "add-secondary", "--armature", "Rig", "--motion", MOTION, "--chain", "w0:nope",
                        "--stroke", "Wing", "--layer", "Flap")
    assert bad.returncode == 1 and "no bone named 'nope'" in bad.stdout + bad.stderr


def test_in_the_panel_add_secondary_line_from_the_selected_bones_then_draw_then_bake():
    scene, arm = rig_with_branch()
    pose_mode_with(arm, ("w0", "w1"), "w1")
    assert bpy.ops.spacetime_sketch.add_secondary_layer() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    item = arm.spacetime_sketch.motions[MOTION]
    layer = item.layers[item.active_layer]
    assert (layer.kind, layer.sec_from, layer.sec_to, layer.gp_layer) == ("secondary", "w0", "w1", "Secondary")
    gp = bpy.data.objects["Stroke"]
    assert gp.data.layers.active.name == "Secondary"
    for frame, line in zip(KEY_FRAMES, WING_KEYS):
        draw("Stroke", "Secondary", frame, line)
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    assert {R.bone_of(c[0]) for c in U.all_keys(arm)} >= {"w0", "w1", "b0", "b3"}
    cam = bpy.data.objects["Camera"]  # (the motion's camera: orthographic from +X, its view plane (y, z))
    for frame, line in zip(KEY_FRAMES, WING_KEYS):
        joints = branch_joints(scene, arm, frame)
        assert np.abs(joints[[0, -1]] - line[[0, -1]][:, 1:]).max() < 2e-3 * 2.0, frame
    assert cam.data.type == 'ORTHO'


def test_bake_all_bakes_the_secondary_lines_too_and_a_rebake_writes_the_same_keys():
    scene, arm, side = with_wing()
    ops().add_secondary(bpy.context, arm, MOTION, "w0", "w1", "Wing", "Flap", camera="Side")
    first = U.all_keys(arm)
    arm.animation_data_clear()
    summaries = ops().rebake_all(bpy.context, [arm])
    assert any("baked the secondary line w0..w1" in n for s in summaries for n in s.notes)
    again = U.all_keys(arm)
    assert again.keys() == first.keys()
    for channel in first:
        np.testing.assert_allclose(again[channel], first[channel], atol=1e-6, err_msg=str(channel))


def test_a_mirrored_secondary_line_keys_the_other_wing_as_its_mirror_image():
    """Issue 13, point 4's mirrored line: the second wing from the first. The rig is symmetric about
    its X axis (wings .L at x = +0.3, .R at x = -0.3, hanging off b1, which moves in the plane
    x = 0); with Mirror, Blender's evaluation of the .R wing is the .L wing's mirror image at every
    frame."""
    from sketch_util import arc_scene_with
    wings = []
    for side, x in (("L", 0.3), ("R", -0.3)):
        wings += [dict(name=f"w0.{side}", head=(x, 1.6, 0.0), tail=(x, 1.6, 1.0), parent="b1"),
                  dict(name=f"w1.{side}", head=(x, 1.6, 1.0), tail=(x, 1.6, 2.0), parent=f"w0.{side}", connect=True)]
    scene, arm = arc_scene_with(wings)
    for frame, line in zip(KEY_FRAMES, WING_KEYS):
        draw("Wing", "Flap", frame, line)
    summary = ops().add_secondary(bpy.context, arm, MOTION, "w0.L", "w1.L", "Wing", "Flap", mirror=True)
    assert any("keyed its mirror line w0.R, w1.R" in n for n in summary.notes), summary.notes
    size = 2.0
    moved = 0.0
    for f in range(FIRST, LAST + 1):
        scene.frame_set(f)
        p = arm.pose.bones
        left = np.array([p["w0.L"].head, p["w1.L"].head, p["w1.L"].tail])
        right = np.array([p["w0.R"].head, p["w1.R"].head, p["w1.R"].tail])
        assert np.abs(right - left * [-1.0, 1.0, 1.0]).max() < 1e-4 * size, (f, left, right)
        moved = max(moved, np.abs(right[-1] - [-0.3, 1.6, 2.0]).max())
    assert moved > 0.5
    draw("Wing", "Other", FIRST, WING_KEYS[0])
    with pytest.raises(U.addon("errors").BakeError) as info:  # (a line without a mirror bone)
        ops().add_secondary(bpy.context, arm, MOTION, "b2", "b3", "Wing", "Other", mirror=True, wins="secondary")
    assert "bone 'b2' has no mirror bone" in str(info.value)
