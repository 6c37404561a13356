"""A line that continues the motion's (issue 13, point 4) in real Blender through the installed
extension: a tail behind the spine, following the same space-time curve later in time, as a body
longer than the drawn window.

The rig: the chain b0..b3 of the arc scene (baked along the arc, seen by the orthographic camera
from +X) and a tail t0, t1 hanging off b0 backwards (t0's head at b0's head), named from its tip
(t1) to its base (t0). Made a continuing secondary layer of the main motion, it is baked with it,
on the motion's own stroke and camera: Blender's evaluation puts every tail joint on the stroke or,
before the stroke's start (the early frames), on its straight extension backwards; the tail's tip
passes each point of the stroke Delta = b_tail / (1 - b) of the range after the main line's root
did (b, b_tail: the two lines' body ratios); the main line's keys are the same, bit for bit, as
without it. Refused in one line, nothing written: a continuing line on a key-lines base, or behind
a motion that bounces; on the command line --continues with --stroke.

Spaces: world (y, z) is the orthographic camera's view plane up to scale (it looks along -X).
"""

import json
import os

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from sketch_util import FIRST, LAST, MOTION, arc, arc_scene_with, distance_to_polyline, draw, ops
from test_bounce_roll import hops_stroke
from test_panel_selection import pose_mode_with

TAIL = [dict(name="t0", head=(0.0, 0.0, 0.0), tail=(0.0, -1.0, 0.0), parent="b0"),
        dict(name="t1", head=(0.0, -1.0, 0.0), tail=(0.0, -2.0, 0.0), parent="t0", connect=True)]
BODY, TAIL_LENGTH = 4.0, 2.0  # the rest lengths of b0..b3 and of the tail


def scene_with_tail(**settings):
    scene, arm = arc_scene_with(TAIL, bake=False)
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", **settings)
    return scene, arm, summary


def joints_yz(scene, arm, frame, ends):
    """The bones' (bone, "head" or "tail") ends in world (y, z) at a frame (Blender's evaluation)."""
    scene.frame_set(frame)
    m, p = arm.matrix_world, arm.pose.bones
    return np.array([m @ getattr(p[bone], end) for bone, end in ends])[:, 1:]


def main_keys(arm):
    return {c: v for c, v in U.all_keys(arm).items() if R.bone_of(c[0]) in ("b0", "b1", "b2", "b3")}


def stroke_and_extension():
    """The arc (y, z) with its straight extension before its start, twice the body's length long."""
    a = arc()[:, 1:]
    back = (a[0] - a[1]) / np.linalg.norm(a[0] - a[1])
    return np.vstack([a[0] + 2.0 * BODY * back, a])


def test_the_tail_follows_the_spine_on_its_curve_later_in_time_and_leaves_the_main_line_alone():
    scene, arm, main = scene_with_tail()
    before = main_keys(arm)
    summary = ops().add_secondary(bpy.context, arm, MOTION, "t1", "t0", "", "", continues=True)
    assert any("baked the secondary line t1..t0" in n for n in summary.notes), summary.notes
    after = main_keys(arm)
    assert after.keys() == before.keys() and all(np.array_equal(after[c], before[c]) for c in before)
    assert {R.bone_of(c[0]) for c in U.all_keys(arm)} >= {"t0", "t1"}
    path = stroke_and_extension()
    frames = range(FIRST, LAST + 1)
    tail = [joints_yz(scene, arm, f, [("t1", "tail"), ("t1", "head"), ("t0", "head")]) for f in frames]  # tip first
    root = np.array([joints_yz(scene, arm, f, [("b0", "head")])[0] for f in frames])
    tol = 0.01 * TAIL_LENGTH
    for f, joints in zip(frames, tail):
        # on the stroke, or on its extension before the start (the early frames)
        assert distance_to_polyline(joints, path).max() < tol, (f, distance_to_polyline(joints, path))
        assert np.linalg.norm(joints[-1] - root[f - FIRST]) < 1e-5  # (the tail's base: the spine's root)
    # The early frames really lie on the extension (the test would pass with the tail still otherwise).
    assert distance_to_polyline(tail[0][:1], arc()[:, 1:]).max() > 0.5 * TAIL_LENGTH
    # Later in time: the tail's tip is where the spine's root was Delta frames before.
    b = main.body_ratio
    delta = (b * TAIL_LENGTH / BODY) / (1.0 - b) * (LAST - FIRST)
    checked = 0
    for f, joints in zip(frames, tail):
        earlier = f - delta
        if earlier < FIRST:
            continue
        k = int(np.floor(earlier - FIRST))
        x = earlier - FIRST - k
        was = root[k] if x == 0.0 else (1 - x) * root[k] + x * root[min(k + 1, len(root) - 1)]
        assert np.linalg.norm(joints[0] - was) < 0.02 * BODY, (f, joints[0], was)
        checked += 1
    assert checked > 10


def test_a_continuing_line_is_stored_and_baked_again_bit_for_bit():
    scene, arm, _ = scene_with_tail()
    ops().add_secondary(bpy.context, arm, MOTION, "t1", "t0", "", "", continues=True)
    (layer,) = [x for x in U.addon("store").read_motion(arm, MOTION).layers if x.kind == "secondary"]
    assert layer.secondary.continues and (layer.stroke, layer.gp_layer) == ("Stroke", "Lines")
    first = R.key_snapshot(arm)
    ops().rebake_all(bpy.context, [arm])
    again = R.key_snapshot(arm)
    assert again.keys() == first.keys()
    for channel in first:
        for prop in R.KEY_FLOATS:
            np.testing.assert_array_equal(again[channel][prop], first[channel][prop], err_msg=str(channel))


def test_a_continuing_line_behind_a_bounce_or_on_key_lines_is_refused_and_nothing_is_written():
    scene, arm = arc_scene_with(TAIL, bake=False)
    U.add_stroke("Hops", hops_stroke(count=3, width=6.0, height=4.0)[0])
    hops = U.bake(stroke="Hops", armature="Rig", from_bone="b0", to_bone="b3")  # (two hops: bounces)
    assert any(p["behavior"] == "bounce" for p in hops.parts), hops.parts
    keys = R.key_snapshot(arm)
    with pytest.raises(U.addon("errors").BakeError, match="continues the line of motion 'b0-b3' along its curve, "
                                                           "but that motion does a bounce at frames"):
        ops().add_secondary(bpy.context, arm, MOTION, "t1", "t0", "", "", continues=True)
    assert R.key_snapshot(arm).keys() == keys.keys()
    assert len(U.addon("store").read_motion(arm, MOTION).layers) == 1
    # On key lines: refused too.
    for frame, line in zip((FIRST, LAST), (arc()[:12], arc()[-12:])):
        draw("Keys", "Lines", frame, line)
    U.bake(stroke="Keys", armature="Rig", from_bone="b0", to_bone="b3", lines="keys", motion="keyed")
    with pytest.raises(U.addon("errors").BakeError, match="that motion's base is key lines"):
        ops().add_secondary(bpy.context, arm, "keyed", "t1", "t0", "", "", continues=True)


def test_add_secondary_continues_on_the_command_line():
    scene_with_tail()
    shot = os.path.join(U.tmp_dir(), f"continuing-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    out = shot.replace(".blend", "-out.blend")
    r = U.run_command(shot, "add-secondary", "--armature", "Rig", "--motion", MOTION, "--chain", "t1:t0",
                      "--continues", "--output", out)
    assert r.returncode == 0 and "baked the secondary line t1..t0" in r.stdout, (r.stdout, r.stderr)
    listed = U.run_command(out, "list", "--json")
    layers = json.loads(listed.stdout[listed.stdout.index("{"):listed.stdout.rindex("}") + 1])["motions"][0]["layers"]
    assert layers[-1]["kind"] == "secondary" and layers[-1]["secondary"]["continues"] is True, layers[-1]
    bad = U.run_command(shot, "add-secondary", "--armature", "Rig", "--motion", MOTION, "--chain", "t1:t0",
                        "--continues", "--stroke", "Stroke")
    assert bad.returncode == 1 and "takes no --stroke" in bad.stdout + bad.stderr, (bad.stdout, bad.stderr)


def test_in_the_panel_a_secondary_line_ticked_continues_bakes_behind_the_spine():
    scene, arm, _ = scene_with_tail()
    pose_mode_with(arm, ("t1", "t0"), "t0")
    assert bpy.ops.spacetime_sketch.add_secondary_layer() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    item = arm.spacetime_sketch.motions[MOTION]
    layer = item.layers[item.active_layer]
    # (named base to tip, as the selection names a parent and its child: the bake turns it round)
    assert (layer.kind, layer.sec_from, layer.sec_to) == ("secondary", "t0", "t1")
    layer.sec_continues = True
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}
    path = stroke_and_extension()
    for f in (FIRST, (FIRST + LAST) // 2, LAST):
        joints = joints_yz(scene, arm, f, [("t1", "tail"), ("t1", "head"), ("t0", "head")])
        assert distance_to_polyline(joints, path).max() < 0.01 * TAIL_LENGTH, f

