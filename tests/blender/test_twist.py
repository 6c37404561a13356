"""Twist with the two cans (issue 13, point 2; paper Sec. 5.3) in real Blender through the installed
extension, measured on Blender's own evaluation of the baked rig.

The scene: an orthographic camera on +X, the arc of sketch_util as the base (path following), and a
rig whose body line b0..b3 has a leg hanging off b1 (not on the line, not keyed). Each bake is
compared with the same motion without the twist: every joint stays where it was (within 1e-6 of the
rig's size), each bone's pose is its untwisted pose turned about its own y axis by the cans' twist
at its middle (within 1e-4 rad, computed here from the cans: cubic Hermite with Catmull-Rom
tangents along the line and over time), the leg turns with b1 about b1's axis, and a twist from 170
to 190 degrees passes through 180 without flipping.
"""

import json
import math
import os

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from sketch_util import CHAIN, FIRST, LAST, MOTION, arc_scene_with, joint_s, ops

FRAMES = list(range(FIRST, LAST + 1))


def scene_with_leg():
    return arc_scene_with([dict(name="leg", head=(0.0, 1.5, 0.0), tail=(0.0, 1.5, -1.0), parent="b1")])


def poses(scene, arm, names=CHAIN + ["leg"]):
    """Blender's evaluation: each bone's armature-space matrix at every frame, {name: F x 4 x 4}."""
    out = {n: [] for n in names}
    for f in FRAMES:
        scene.frame_set(f)
        for n in names:
            out[n].append(np.array(arm.pose.bones[n].matrix, dtype=np.float64))
    return {n: np.array(v) for n, v in out.items()}


def hermite(x, y, at):
    """Cubic Hermite through (x, y) with Catmull-Rom tangents, one-sided at the ends, held beyond."""
    x, y = list(x), list(y)
    if len(x) == 1 or at <= x[0]:
        return y[0]
    if at >= x[-1]:
        return y[-1]
    k = max(i for i in range(len(x) - 1) if x[i] <= at)

    def slope(i):
        if i == 0:
            return (y[1] - y[0]) / (x[1] - x[0])
        if i == len(x) - 1:
            return (y[-1] - y[-2]) / (x[-1] - x[-2])
        return (y[i + 1] - y[i - 1]) / (x[i + 1] - x[i - 1])
    h = x[k + 1] - x[k]
    u = (at - x[k]) / h
    return ((1 + 2 * u) * (1 - u) ** 2 * y[k] + u * (1 - u) ** 2 * h * slope(k) + u * u * (3 - 2 * u) * y[k + 1]
            + u * u * (u - 1) * h * slope(k + 1))


def twist_at(cans, s, frame):
    """cans: (s, frame, degrees); the twist in radians."""
    frames = sorted({c[1] for c in cans})
    per_time = []
    for f in frames:
        along = sorted((c[0], math.radians(c[2])) for c in cans if c[1] == f)
        per_time.append(hermite([a for a, _ in along], [b for _, b in along], s))
    return hermite(frames, per_time, frame)


def roll_between(before, after):
    """The angle about the bone's own y axis taking `before` to `after` (F x 4 x 4 each), and how far
    the turn is from being about y (its axis' x and z parts)."""
    rel = np.linalg.inv(before[:, :3, :3]) @ after[:, :3, :3]
    angle = np.arctan2(rel[:, 0, 2] - rel[:, 2, 0], rel[:, 0, 0] + rel[:, 2, 2])
    off_axis = np.abs(rel[:, 1, :] - [0.0, 1.0, 0.0]).max()
    return angle, off_axis


def middles(arm):
    s = joint_s(arm)
    return 0.5 * (s[:-1] + s[1:])


CANS = [(0.0, 1, 0.0), (1.0, 1, 30.0), (0.0, 41, -20.0), (1.0, 41, 120.0), (0.5, 21, 60.0)]


def test_a_twist_rolls_each_bone_about_its_axis_keeps_the_joints_and_turns_the_leg():
    scene, arm = scene_with_leg()
    before = poses(scene, arm)
    summary = ops().add_twist(bpy.context, arm, MOTION, CANS)
    assert summary.chain == CHAIN
    after = poses(scene, arm)
    size = sum(b.length for b in arm.data.bones)
    for n in CHAIN:  # the joints: heads (and each bone's tail, the next one's head) where they were
        assert np.abs(after[n][:, :3, 3] - before[n][:, :3, 3]).max() < 1e-6 * size, n
    tail = np.array([0.0, arm.data.bones["b3"].length, 0.0, 1.0])
    assert np.abs(after["b3"] @ tail - before["b3"] @ tail).max() < 1e-6 * size
    turned = 0.0
    for k, n in enumerate(CHAIN):
        angle, off_axis = roll_between(before[n], after[n])
        want = np.array([twist_at(CANS, middles(arm)[k], f) for f in FRAMES])
        assert off_axis < 1e-5, n
        assert np.abs((angle - want + np.pi) % (2 * np.pi) - np.pi).max() < 1e-4, (n, np.abs(angle - want).max())
        turned = max(turned, np.abs(want).max())
    assert turned > 1.0
    # The leg (off the line, not keyed) turns with b1: its pose is b1's twist applied in b1's frame.
    in_b1 = np.linalg.inv(before["b1"]) @ before["leg"]
    np.testing.assert_allclose(after["leg"], after["b1"] @ in_b1, atol=1e-5)
    angle, _ = roll_between(before["b1"], after["b1"])
    leg_tail = np.array([0.0, arm.data.bones["leg"].length, 0.0, 1.0])  # (its head sits on b1's axis)
    leg_moved = np.linalg.norm((after["leg"] @ leg_tail - before["leg"] @ leg_tail)[:, :3], axis=1)
    assert leg_moved.max() > 0.3 and np.abs(angle).max() > 0.5
    assert "leg" not in {R.bone_of(p) for p, _ in U.all_keys(arm)}


def test_a_twist_from_170_to_190_degrees_turns_through_180_without_a_flip():
    scene, arm = scene_with_leg()
    before = poses(scene, arm)
    ops().add_twist(bpy.context, arm, MOTION, [(0.5, 1, 170.0), (0.5, 41, 190.0)])
    after = poses(scene, arm)
    angle, _ = roll_between(before["b2"], after["b2"])
    unwrapped = np.unwrap(angle)
    assert np.abs(np.diff(unwrapped)).max() < math.radians(2.0)  # a steady turn, no jump
    np.testing.assert_allclose(np.degrees(unwrapped[[0, 20, 40]]) % 360, [170.0, 180.0, 190.0], atol=0.01)


def test_cans_stack_on_one_layer_and_a_muted_twist_gives_the_motion_without_it():
    scene, arm = scene_with_leg()
    keys = U.all_keys(arm)
    ops().add_twist(bpy.context, arm, MOTION, [(0.5, 10, 45.0)])
    ops().add_twist(bpy.context, arm, MOTION, [(0.5, 30, -45.0), (0.5, 10, 90.0)])  # (replaces the one at 0.5@10)
    stored = U.addon("store").read_motion(arm, MOTION).layers[-1]
    assert stored.kind == "twist" and [(c.s, c.frame, round(math.degrees(c.angle), 4)) for c in stored.cans] == \
        [(0.5, 10.0, 90.0), (0.5, 30.0, -45.0)]
    ops().edit_layer(bpy.context, arm, MOTION, stored.name, mute=True)
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)


@pytest.mark.parametrize("cans, words", [
    ([(1.5, 10, 20.0)], ["outside the body line"]),
    ([(0.5, 80, 20.0)], ["lies outside the motion's frames 1-41"]),
    ([], ["at least one can"]),
])
def test_bad_cans_are_refused_in_one_line_and_nothing_changes(cans, words):
    scene, arm = scene_with_leg()
    keys, layers = U.all_keys(arm), U.addon("store").read_motion(arm, MOTION).layers
    with pytest.raises(U.addon("errors").BakeError) as info:
        ops().add_twist(bpy.context, arm, MOTION, cans)
    text = str(info.value)
    assert "\n" not in text and all(w in text for w in words), text
    assert U.addon("store").read_motion(arm, MOTION).layers == layers
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)


def test_add_twist_on_the_command_line():
    scene, arm = scene_with_leg()
    before = poses(scene, arm)
    shot = os.path.join(U.tmp_dir(), f"twist-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    out = shot.replace(".blend", "-out.blend")
    r = U.run_command(shot, "add-twist", "--armature", "Rig", "--motion", MOTION, "--at", "0@1:0", "--at",
                      "1@41:90", "--output", out)
    assert r.returncode == 0, (r.stdout, r.stderr)
    listed = U.run_command(out, "list", "--json")
    layers = json.loads(listed.stdout[listed.stdout.index("{"):listed.stdout.rindex("}") + 1])["motions"][0]["layers"]
    assert layers[-1]["kind"] == "twist" and [c["degrees"] for c in layers[-1]["cans"]] == pytest.approx([0.0, 90.0])
    bpy.ops.wm.open_mainfile(filepath=out)
    scene, arm = bpy.context.scene, bpy.data.objects["Rig"]
    after = poses(scene, arm)
    angle, _ = roll_between(before["b3"], after["b3"])
    want = np.array([twist_at([(0.0, 1, 0.0), (1.0, 41, 90.0)], middles(arm)[3], f) for f in FRAMES])
    assert np.abs(angle - want).max() < 1e-4
    bad = U.run_command(shot, "add-twist", "--armature", "Rig", "--motion", MOTION, "--at", "half@1:0")
    assert bad.returncode != 0 and "S@FRAME:DEGREES" in bad.stdout + bad.stderr
    # A can at a point of the curve: S@curve=U:DEGREES (its frame found by the bake).
    r = U.run_command(shot, "add-twist", "--armature", "Rig", "--motion", MOTION, "--at", "0.5@curve=0.6:60",
                      "--output", out)
    assert r.returncode == 0, (r.stdout, r.stderr)
    listed = U.run_command(out, "list", "--json")
    (can,) = json.loads(listed.stdout[listed.stdout.index("{"):listed.stdout.rindex("}") + 1])["motions"][0]["layers"][-1]["cans"]
    assert can["curve"] == pytest.approx(0.6) and FIRST < can["frame"] < LAST, can


def test_in_the_panel_add_a_can_set_its_roll_bake_and_remove_it():
    scene, arm = scene_with_leg()
    before = poses(scene, arm)
    keys = U.all_keys(arm)
    bpy.context.view_layer.objects.active = arm
    scene.frame_set(21)
    assert bpy.ops.spacetime_sketch.add_can() == {'FINISHED'}  # (stored, not baked: its roll is 0)
    item = arm.spacetime_sketch.motions[MOTION]
    layer = item.layers[item.active_layer]
    assert layer.kind == "twist" and len(layer.cans) == 1
    can = layer.cans[layer.active_can]
    assert (can.s, can.frame, can.angle) == (0.5, 21.0, 0.0)
    can.angle = math.radians(75.0)
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    after = poses(scene, arm)
    for k, n in enumerate(CHAIN):  # one can: the same roll everywhere, at every frame
        angle, _ = roll_between(before[n], after[n])
        assert np.abs(angle - math.radians(75.0)).max() < 1e-4, n
    assert bpy.ops.spacetime_sketch.remove_can() == {'FINISHED'}  # (baked again: no twist left)
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.allclose(after[c], keys[c], atol=1e-6) for c in keys)


def test_a_can_at_a_point_of_the_curve_turns_when_the_body_passes_there_and_follows_a_redrawn_curve():
    """A can placed at a point of the space-time curve (60% along it): its frame is when the body's
    middle passes there (Blender's evaluation puts the middle nearest that point then), the twist
    there is its roll, and redrawing the curve moves its frame. On key lines it is refused."""
    from sketch_util import arc, draw
    scene, arm = scene_with_leg()
    store = U.addon("store")
    ops().add_twist(bpy.context, arm, MOTION, [(0.5, 1, 0.0), (0.5, None, 60.0, 0.6)])

    def curve_can():
        (layer,) = [x for x in store.read_motion(arm, MOTION).layers if x.kind == "twist"]
        return next(c for c in layer.cans if c.u is not None)
    frame = curve_can().frame
    assert curve_can().u == pytest.approx(0.6) and FIRST < frame < LAST

    def passing_frame(points):  # the frame at which the line's middle is nearest the stroke's point 60% along
        yz = np.asarray(points)[:, 1:]
        arc_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(yz, axis=0), axis=1))])
        target = np.array([np.interp(0.6 * arc_len[-1], arc_len, yz[:, k]) for k in (0, 1)])
        s = joint_s(arm)
        d = []
        for f in FRAMES:
            scene.frame_set(f)
            m, p = arm.matrix_world, arm.pose.bones
            joints = np.array([m @ p[n].head for n in CHAIN] + [m @ p[CHAIN[-1]].tail])[:, 1:]
            middle = np.array([np.interp(0.5, s, joints[:, k]) for k in (0, 1)])
            d.append(np.linalg.norm(middle - target))
        k = int(np.argmin(d))
        return FRAMES[k]
    assert abs(passing_frame(arc()) - frame) <= 1.0, (passing_frame(arc()), frame)
    # The roll at that frame is the can's (the twist between the two cans: computed here from them).
    after = poses(scene, arm)
    cans = [(0.5, 1, 0.0), (0.5, frame, 60.0)]
    k = int(round(frame)) - FIRST
    want = twist_at(cans, middles(arm)[1], FRAMES[k])
    ops().edit_layer(bpy.context, arm, MOTION, "Twist", mute=True)
    plain = poses(scene, arm)
    angle, _ = roll_between(plain["b1"][k:k + 1], after["b1"][k:k + 1])
    assert abs(angle[0] - want) < 1e-4, (angle[0], want)
    ops().edit_layer(bpy.context, arm, MOTION, "Twist", mute=False)
    # Redrawn flatter and longer: the body passes 60% of it at another frame, and the can follows.
    longer = arc(top=2.0, bend=0.03, half=9.0)
    draw("Stroke", "Lines", FIRST, longer)
    ops().rebake(bpy.context, arm, MOTION)
    assert curve_can().frame != pytest.approx(frame, abs=0.5)
    assert abs(passing_frame(longer) - curve_can().frame) <= 1.0
    # On key lines: refused, in one line.
    for f, line in ((FIRST, longer[:15]), (LAST, longer[-15:])):
        draw("Keys", "K", f, line)
    with pytest.raises(U.addon("errors").BakeError, match="timed by a point of the space-time curve, but the "
                                                           "motion's base is key lines"):
        ops().set_base(bpy.context, arm, MOTION, "Keys", "K", lines="keys")
