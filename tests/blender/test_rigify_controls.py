"""A body line named by what the animator sees on a generated Rigify rig, baked on its controls (issue 12,
points 2 and 3), in real Blender through the installed extension.

The rig is the one Rigify generates from its Basic Human metarig (1.5 s; the Human's face takes a
minute). Its left arm switched to FK (`upper_arm_parent.L["IK_FK"] = 1`), the body line is named by its
ORG bones (`ORG-upper_arm.L`..`ORG-hand.L`, each a full Copy Transforms of an FK control) or by the FK
controls themselves (`upper_arm_fk.L`..`hand_fk.L`, through the mechanism bone `MCH-hand_fk.L`). The
bake keys the three FK controls only, keeps every setting of the rig, and Blender's own evaluation of
the whole rig (constraints, drivers, the tweak and DEF bones) puts the visible joints (the heads of
DEF-upper_arm.L, DEF-forearm.L, DEF-hand.L and the tail of DEF-hand.L) on the drawn line, projected
through the camera, within 0.5% of the line's length at every frame (the solve is exact there). In IK
the bake is refused in one line that says to switch to FK. (The spine: test_rigify_spine.py.)

Spaces: _as armature space, _ws world, _vp the camera's view plane (as rig_util projects).
"""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R

FRAMES = (1, 24)
ORG_LINE = ("ORG-upper_arm.L", "ORG-hand.L")
FK_LINE = ("upper_arm_fk.L", "hand_fk.L")
ARM = ["ORG-upper_arm.L", "ORG-forearm.L", "ORG-hand.L"]  # the left arm's bones, shoulder to hand
CONTROLS = ["upper_arm_fk.L", "forearm_fk.L", "hand_fk.L"]
# The visible joints: (bone, end) of the deform bones the animator sees.
DEF_JOINTS = [("DEF-upper_arm.L", "head"), ("DEF-forearm.L", "head"), ("DEF-hand.L", "head"), ("DEF-hand.L", "tail")]
EXACT = 0.005  # of the line's projected length


def generated_rig():
    """Rigify's Basic Human generated headless, named Rig; the metarig hidden."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    return R.generate_rigify()


def set_fk(rig, value=1.0):
    rig.pose.bones["upper_arm_parent.L"]["IK_FK"] = value
    rig.update_tag()
    bpy.context.view_layer.update()


def shot(rig, stroke="arc_steady", width=1.1):
    """A perspective camera across the left arm and a recorded pen stroke in front of it, about as long
    as the arm (the arm turns and stretches a little to follow it)."""
    rest_as = R.chain_rest_as(rig, ARM)
    cam, points_ws, _ = R.camera_and_stroke(rig, rest_as, (0, 0, 1), FRAMES, stroke=stroke, width=width)
    return cam, points_ws


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[1], frames=FRAMES, **settings)


rig_state = R.rig_state
keyed_bones = R.keyed_bones


def visible_joints_vp(rig, cam, frames):
    """Blender's evaluation of the whole rig at each frame: the DEF joints projected into the view
    plane, (F, J, 2)."""
    joints_vp, cams, _ = R.joints_vp(rig, cam, frames, DEF_JOINTS)
    return joints_vp, cams


def off_the_line(rig, cam, stroke_ws, summary):
    """Per frame and visible joint, its distance to the drawn line (the stroke's projection) and to the
    joint's target on the line of action, both over the stroke's projected length."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    joints_vp, cams = visible_joints_vp(rig, cam, frames)
    return R.distances_to_line(joints_vp, cams, stroke_ws, summary.targets_vp)


@pytest.mark.parametrize("line", [ORG_LINE, FK_LINE], ids=["org-bones", "fk-controls"])
def test_fk_arm_named_by_what_the_animator_sees_puts_the_visible_joints_on_the_line(line):
    rig = generated_rig()
    set_fk(rig)
    cam, stroke_ws = shot(rig)
    before = rig_state(rig, keyed=CONTROLS)
    summary = bake(line)
    # Only the FK controls are keyed, and nothing else of the rig changed.
    assert summary.chain == CONTROLS, summary.chain
    assert keyed_bones(rig) == set(CONTROLS)
    assert summary.changed_settings == {}
    assert any("keyed the controls upper_arm_fk.L, forearm_fk.L, hand_fk.L" in n for n in summary.notes), summary.notes
    assert rig_state(rig, keyed=CONTROLS) == before
    # The arm really moves (the test could not pass with the rig left at rest)...
    to_line, to_target = off_the_line(rig, cam, stroke_ws, summary)
    frames = range(FRAMES[0], FRAMES[1] + 1)
    joints_vp, _ = visible_joints_vp(rig, cam, frames)
    assert np.linalg.norm(joints_vp[-1] - joints_vp[0], axis=1).max() > 0.05 * np.abs(joints_vp[0]).max()
    # ...and Blender's evaluation of its deform bones lies on the drawn line, at the solved targets.
    assert to_target.max() < EXACT, to_target.max()
    assert to_line.max() < EXACT, to_line.max()


def test_the_org_line_and_the_fk_line_write_the_same_keys():
    rig = generated_rig()
    set_fk(rig)
    shot(rig)
    bake(ORG_LINE)
    org = R.key_snapshot(rig)
    bake(FK_LINE)
    fk = R.key_snapshot(rig)
    assert org.keys() == fk.keys()
    for channel in org:
        for prop in R.KEY_FLOATS:
            np.testing.assert_array_equal(org[channel][prop], fk[channel][prop], err_msg=str(channel))


def test_sparse_keys_on_the_controls_stay_on_the_line():
    rig = generated_rig()
    set_fk(rig)
    cam, stroke_ws = shot(rig, stroke="arc_bursty")
    summary = bake(ORG_LINE, keys="sparse")
    assert keyed_bones(rig) == set(CONTROLS)
    assert 0 < summary.key_frames < FRAMES[1] - FRAMES[0] + 1
    to_line, to_target = off_the_line(rig, cam, stroke_ws, summary)
    # Sparse keys drift from the exact solution within their tolerance (of the line's length).
    assert to_target.max() < 0.02, to_target.max()
    assert to_line.max() < 0.02, to_line.max()


def refused(rig, line, *words, **settings):
    return R.refused(rig, lambda: bake(line, **settings), *words)


@pytest.mark.parametrize("line", [ORG_LINE, ("DEF-upper_arm.L", "DEF-hand.L")], ids=["org-bones", "def-bones"])
def test_an_arm_in_ik_is_refused_with_switch_to_fk(line):
    rig = generated_rig()
    set_fk(rig, 0.0)
    shot(rig)
    if line[0].startswith("ORG-"):
        refused(rig, line, "bone 'ORG-upper_arm.L' follows 'upper_arm_ik.L', which is moved by the IK constraint 'IK' on bone "
                "'MCH-forearm_ik.L'",
                'switch the limb to FK first (its IK/FK switch, pose.bones["upper_arm_parent.L"]["IK_FK"])')
    else:
        refused(rig, line, "bone 'DEF-upper_arm.L'", "Stretch To", "name the controls")
