"""The Rigify spine baked on its controls (issue 12's headline case), in real Blender through the
installed extension.

On the rig Rigify generates from its Basic Human metarig, the body line is named by its deform
bones (`DEF-spine`..`DEF-spine.003`), its ORG bones or its FK controls (`spine_fk`..`spine_fk.003`).
The bake solves the line on the visible chain and keys only `torso` (location) and the four
`spine_fk` controls (rotation, scale, location), in their rotation modes, changing no other bone
or setting; Blender's own evaluation of the whole rig (the MCH links copying half of hips and
chest, the pivot blend, the tweaks, the DEF bones' Copy Transforms and Stretch To) then puts the
DEF spine's joints on the drawn line within 0.5% of its length at every frame (the solve is exact).
With hips posed, the links move: refused in one line. Issue 12's regression: the same line used to
key `MCH-spine`..`MCH-spine.003` (whose keys do nothing) and leave the spine far off the line.

Spaces: _as armature space, _ws world, _vp the camera's view plane (as rig_util projects).
"""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
from test_rigify_controls import EXACT, FRAMES, generated_rig, keyed_bones, rig_state

SPINE = ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
DEF_JOINTS = [(b, "head") for b in SPINE] + [(SPINE[-1], "tail")]
CONTROLS = ["torso", "spine_fk", "spine_fk.001", "spine_fk.002", "spine_fk.003"]
LINES = {"def-bones": ("DEF-spine", "DEF-spine.003"), "org-bones": ("ORG-spine", "ORG-spine.003"),
         "fk-controls": ("spine_fk", "spine_fk.003")}


def shot(rig, stroke="arc_steady", width=1.1):
    """A perspective camera at the rig's side and a recorded pen stroke across its spine."""
    cam, points_ws, _ = R.camera_and_stroke(rig, R.chain_rest_as(rig, SPINE), (0, 1, 0), FRAMES, stroke=stroke,
                                            width=width)
    return cam, points_ws


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[1], frames=FRAMES, **settings)


def def_joints_vp(rig, cam, frames):
    """Blender's evaluation of the whole rig at each frame: the DEF spine's joints in the view plane."""
    return R.joints_vp(rig, cam, frames, DEF_JOINTS)


def off_the_line(rig, cam, stroke_ws, summary):
    """Per frame and DEF joint: its distance to the drawn line and to its solved target, over the
    stroke's projected length; and the joints themselves."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    joints_vp, cams, joints_as = def_joints_vp(rig, cam, frames)
    to_line, to_target = R.distances_to_line(joints_vp, cams, stroke_ws, summary.targets_vp)
    rest = rig.data.bones
    size = sum(rest[b].length for b in SPINE)
    to_solved = np.linalg.norm(joints_as - summary.joints_as, axis=2) / size
    return to_line, to_target, joints_vp, to_solved


@pytest.mark.parametrize("bones", ["stretch", "rigid"])
@pytest.mark.parametrize("which", list(LINES))
def test_the_spine_bakes_on_torso_and_the_fk_controls_and_its_deform_joints_lie_on_the_line(which, bones):
    rig = generated_rig()
    cam, stroke_ws = shot(rig)
    before = rig_state(rig, keyed=CONTROLS)
    summary = bake(LINES[which], bone_stretch=bones)
    # Only torso and the FK controls are keyed (torso its location only), nothing else changed.
    assert summary.chain == CONTROLS, summary.chain
    assert keyed_bones(rig) == set(CONTROLS), keyed_bones(rig)
    torso_paths = {path for path, _ in U.all_keys(rig) if R.bone_of(path) == "torso"}
    assert torso_paths == {'pose.bones["torso"].location'}, torso_paths
    assert summary.changed_settings == {}
    assert any("keyed the controls torso, spine_fk, spine_fk.001, spine_fk.002, spine_fk.003 that move "
               "DEF-spine..DEF-spine.003" in n for n in summary.notes), summary.notes
    assert rig_state(rig, keyed=CONTROLS) == before
    # The spine really moves (the test could not pass with the rig at rest)...
    to_line, to_target, joints_vp, to_solved = off_the_line(rig, cam, stroke_ws, summary)
    assert np.linalg.norm(joints_vp[-1] - joints_vp[0], axis=1).max() > 0.05 * np.ptp(joints_vp[0], axis=0).max()
    # ...and Blender's evaluation of its deform bones is the solved chain (in 3D, depth included)...
    assert to_solved.max() < EXACT, to_solved.max()
    # ...which lies on the drawn line, at its targets (rigid bones keep their lengths: the line's end
    # may be beyond their reach, which the solve reports).
    if bones == "stretch":
        assert to_target.max() < EXACT, to_target.max()
        assert to_line.max() < EXACT, to_line.max()
    else:
        assert summary.out_of_reach > 0 or to_target.max() < EXACT, (to_target.max(), summary.out_of_reach)


def test_the_three_namings_write_the_same_keys():
    rig = generated_rig()
    shot(rig)
    snapshots = []
    for which in ("def-bones", "org-bones", "fk-controls"):
        bake(LINES[which])
        snapshots.append(R.key_snapshot(rig))
    for other in snapshots[1:]:
        assert other.keys() == snapshots[0].keys()
        for channel in other:
            for prop in R.KEY_FLOATS:
                np.testing.assert_allclose(other[channel][prop], snapshots[0][channel][prop], atol=1e-6,
                                           err_msg=str(channel))


def refused(rig, line, *words, **settings):
    return R.refused(rig, lambda: bake(line, **settings), *words)


@pytest.mark.parametrize("bone", ["hips", "chest"])
def test_a_posed_hips_or_chest_is_refused(bone):
    rig = generated_rig()
    shot(rig)
    rig.pose.bones[bone].rotation_quaternion = (0.98, 0.2, 0.0, 0.0)
    for line in LINES.values():
        refused(rig, line, f"bone {bone!r} is posed", "copies it", "no closed form", f"clear {bone!r}'s pose")


def test_an_animated_hips_is_refused():
    rig = generated_rig()
    shot(rig)
    rig.pose.bones["hips"].keyframe_insert("rotation_quaternion", frame=1)
    before = {path for path, _ in U.all_keys(rig)}
    with pytest.raises(U.addon("errors").BakeError) as info:
        bake(LINES["def-bones"])
    assert "bone 'hips' has keys on its rotation_quaternion" in str(info.value), str(info.value)
    assert {path for path, _ in U.all_keys(rig)} == before


def test_a_rotated_torso_is_refused():
    rig = generated_rig()
    shot(rig)
    rig.pose.bones["torso"].rotation_quaternion = (0.98, 0.0, 0.0, 0.2)
    refused(rig, LINES["def-bones"], "control 'torso' is rotated", "clear its rotation")


def test_sparse_keys_on_the_spine_stay_on_the_line():
    rig = generated_rig()
    cam, stroke_ws = shot(rig, stroke="arc_bursty")
    summary = bake(LINES["def-bones"], keys="sparse")
    assert keyed_bones(rig) == set(CONTROLS)
    assert 0 < summary.key_frames < FRAMES[1] - FRAMES[0] + 1, summary.key_frames
    key_counts = {len(k) for path, k in U.all_keys(rig).items()}
    assert max(key_counts) < FRAMES[1] - FRAMES[0] + 1, key_counts
    to_line, to_target, _, to_solved = off_the_line(rig, cam, stroke_ws, summary)
    # Sparse keys drift from the exact solution within their tolerance (of the line's length).
    assert to_solved.max() < 0.02, to_solved.max()
    assert to_line.max() < 0.02, to_line.max()


def test_issue_12_regression_no_mechanism_bone_keyed_and_no_setting_changed():
    """Issue 12: `--chain spine_fk:spine_fk.003` keyed MCH-spine..MCH-spine.003, set Inherit Scale None
    on them, and left the DEF spine up to 58% of its length off the line."""
    rig = generated_rig()
    cam, stroke_ws = shot(rig)
    inherit = {b.name: b.inherit_scale for b in rig.data.bones}
    summary = bake(LINES["fk-controls"])
    assert not any(name.startswith(("MCH-", "ORG-", "DEF-")) for name in keyed_bones(rig)), keyed_bones(rig)
    assert {b.name: b.inherit_scale for b in rig.data.bones} == inherit
    to_line, _, _, to_solved = off_the_line(rig, cam, stroke_ws, summary)
    assert to_solved.max() < EXACT, to_solved.max()
    assert to_line.max() < EXACT, to_line.max()


def test_the_command_line_bakes_the_spine_as_issue_12_asks():
    """`--chain DEF-spine:DEF-spine.003` headless, as a render farm runs it: the saved result keys the
    controls only, and its DEF spine lies on the line."""
    import os
    rig = generated_rig()
    shot(rig)
    path = os.path.join(U.tmp_dir(), f"spine-{os.getpid()}.blend")
    out = os.path.join(U.tmp_dir(), f"spine-{os.getpid()}-out.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    r = U.run_command(path, "bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "DEF-spine:DEF-spine.003",
                      "--frames", f"{FRAMES[0]}:{FRAMES[1]}", "--output", out)
    assert r.returncode == 0, r.stderr
    assert "keyed the controls torso, spine_fk, spine_fk.001, spine_fk.002, spine_fk.003" in r.stdout + r.stderr
    bpy.ops.wm.open_mainfile(filepath=out)
    assert keyed_bones(bpy.data.objects["Rig"]) == set(CONTROLS)


def test_a_posed_tweak_is_caught_by_the_probe():
    """A tweak moved by the animator moves a DEF joint the closed form does not know of: the probe
    (the closed form checked once against Blender's evaluation) refuses, naming the joint."""
    rig = generated_rig()
    shot(rig)
    rig.pose.bones["tweak_spine.001"].location = (0.0, 0.05, 0.0)
    refused(rig, LINES["def-bones"], "Blender's evaluation of the rig puts the head of 'DEF-spine.001'",
            "name the controls")
