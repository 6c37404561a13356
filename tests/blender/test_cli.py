"""The headless command: `blender -b shot.blend --command spacetime_sketch bake ...`, run as a
render farm would, in a separate Blender process using the installed extension."""

import os

import bpy
import numpy as np
import pytest

import blender_util as U


run, digest = U.run_command, U.digest


@pytest.fixture
def shot(tmp_path_factory):
    """A saved scene: an arc stroke, a 3-bone chain, a camera, and keys on another bone and the object."""
    U.new_scene()
    U.add_camera(orthographic=True)
    n = 30
    y = np.linspace(-7, 7, n)
    U.add_stroke("Stroke", np.column_stack([np.zeros(n), y, 3 - 0.1 * y ** 2]))
    U.add_stroke("Dot", [[0.0, 0.0, 0.0]])
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 3.5, 0)])
    arm.keyframe_insert("location", frame=2)
    arm.pose.bones["b3"].keyframe_insert("location", frame=4)
    path = os.path.join(U.tmp_dir(), f"shot-{os.getpid()}-{len(os.listdir(U.tmp_dir()))}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


BAKE = ["bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "b0:b2"]


def test_help_explains_every_option(shot):
    r = run(shot, "bake", "--help")
    assert r.returncode == 0, r.stderr
    for option in ("--stroke", "--armature", "--chain", "--camera", "--frames", "--output", "--timing"):
        assert option in r.stdout


def test_bake_in_place_then_again_gives_the_same_keys(shot):
    r = run(shot, *BAKE, "--frames", "1:30")
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line.startswith("spacetime_sketch:")]
    assert len(lines) == 1 and "baked motion 'b0-b2': 3 bones" in lines[0] and "frames 1-30" in lines[0], r.stdout
    bpy.ops.wm.open_mainfile(filepath=shot)
    arm = bpy.data.objects["Rig"]
    first = U.all_keys(arm)
    assert len(first[('pose.bones["b1"].rotation_quaternion', 0)]) == 30
    assert ("location", 0) in first and ('pose.bones["b3"].location', 0) in first  # kept
    assert ('pose.bones["b0"].location', 2) in first  # the root moves
    assert [m.name for m in arm.spacetime_sketch.motions] == ["b0-b2"]
    # The same bake again is refused: the motion exists (and the file is untouched) ...
    before = digest(shot)
    r = run(shot, *BAKE, "--frames", "1:30")
    assert r.returncode == 1 and "already has a motion named 'b0-b2': pass --replace" in r.stderr, r.stderr
    assert digest(shot) == before
    # ... while rebaking the stored motion, or replacing it with the same words, gives the same keys.
    for again in (["rebake", "--armature", "Rig", "--motion", "b0-b2"], [*BAKE, "--frames", "1:30", "--replace"]):
        r = run(shot, *again)
        assert r.returncode == 0, r.stderr
        bpy.ops.wm.open_mainfile(filepath=shot)
        second = U.all_keys(bpy.data.objects["Rig"])
        assert second.keys() == first.keys()
        for key in first:
            np.testing.assert_array_equal(second[key], first[key])


def test_output_leaves_the_shot_untouched(shot):
    before = digest(shot)
    out = os.path.join(os.path.dirname(shot), "out-" + os.path.basename(shot))
    r = run(shot, *BAKE, "--output", out)
    assert r.returncode == 0, r.stderr
    assert digest(shot) == before
    bpy.ops.wm.open_mainfile(filepath=out)
    keys = U.all_keys(bpy.data.objects["Rig"])
    scene = bpy.context.scene
    assert len(keys[('pose.bones["b2"].scale', 1)]) == scene.frame_end - scene.frame_start + 1


@pytest.mark.parametrize("args, message", [
    (["--stroke", "Nope"], "no object named 'Nope'"),
    (["--armature", "Stroke"], "not a armature"),
    (["--chain", "b0:b9"], "no bone named 'b9'"),
    (["--chain", "b0b2"], "FROM_BONE:TO_BONE"),
    (["--stroke", "Dot"], "1 point: at least 2 are needed"),
    (["--camera", "Nope"], "no object named 'Nope'"),
    (["--frames", "10:5"], "empty or reversed"),
    (["--frames", "a:b"], "whole frame numbers"),
    (["--timing", "fast"], "invalid choice"),
])
def test_bad_input_is_one_line_and_writes_nothing(shot, args, message):
    before = digest(shot)
    words = dict(zip(BAKE[1::2], BAKE[2::2]))
    words.update(zip(args[::2], args[1::2]))
    out = shot + ".out.blend"
    r = run(shot, "bake", *[w for kv in words.items() for w in kv], "--output", out)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and message in errors[0], r.stderr
    assert digest(shot) == before and not os.path.exists(out)


def test_no_camera_is_an_error(shot):
    bpy.ops.wm.open_mainfile(filepath=shot)
    bpy.data.objects.remove(bpy.data.objects["Camera"])
    bpy.ops.wm.save_mainfile()
    before = digest(shot)
    r = run(shot, *BAKE)
    assert r.returncode == 1 and "has no camera" in r.stderr, r.stderr
    assert digest(shot) == before


def test_sparse_volume_bake_from_the_command_line(shot):
    """--keys sparse --bone-stretch volume --inherit-stretch: fewer Bezier keys, volume scale, settings kept,
    and the report says so."""
    report = os.path.join(os.path.dirname(shot), "report-" + os.path.basename(shot) + ".json")
    r = run(shot, *BAKE, "--frames", "1:48", "--keys", "sparse", "--tolerance", "0.005", "--bone-stretch",
            "volume", "--inherit-stretch", "--report", report)
    assert r.returncode == 0, r.stderr
    assert "sparse:" in r.stdout and "set inherit_scale" not in r.stdout, r.stdout
    import json
    with open(report) as f:
        data = json.load(f)
    assert data["bone_stretch"] == "volume" and 2 <= data["key_frames"] < 48 and data["key_error"] <= 0.005
    bpy.ops.wm.open_mainfile(filepath=shot)
    arm = bpy.data.objects["Rig"]
    assert [arm.data.bones[n].inherit_scale for n in ("b1", "b2")] == ['FULL', 'FULL']  # as the rig had them
    anim = arm.animation_data
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        fcurves = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot).fcurves
    else:
        fcurves = anim.action.fcurves
    fc = fcurves.find('pose.bones["b1"].scale', index=1)
    points = fc.keyframe_points
    assert len(points) == data["key_frames"]
    assert {p.interpolation for p in points} == {'BEZIER'} and {p.handle_left_type for p in points} == {'ALIGNED'}
    stretched = False
    for point in points:  # at the keys, the volume is kept exactly
        bpy.context.scene.frame_set(int(round(point.co.x)))
        sx, sy, sz = arm.pose.bones["b1"].scale
        assert abs(sx - sy ** -0.5) < 1e-5 and abs(sz - sy ** -0.5) < 1e-5
        stretched = stretched or abs(sy - 1.0) > 0.01
    assert stretched
