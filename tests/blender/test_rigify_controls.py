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
CONTROLS = ["upper_arm_fk.L", "forearm_fk.L", "hand_fk.L"]
# The visible joints: (bone, end) of the deform bones the animator sees.
DEF_JOINTS = [("DEF-upper_arm.L", "head"), ("DEF-forearm.L", "head"), ("DEF-hand.L", "head"), ("DEF-hand.L", "tail")]
EXACT = 0.005  # of the line's projected length


def generated_rig():
    """Rigify's Basic Human generated headless, named Rig; the metarig hidden."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    R.enable_rigify()
    assert bpy.ops.object.armature_basic_human_metarig_add() == {'FINISHED'}
    metarig = bpy.context.active_object
    before = set(bpy.data.objects)
    assert bpy.ops.pose.rigify_generate() == {'FINISHED'}
    (rig,) = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    rig.name = "Rig"
    metarig.hide_set(True)
    bpy.context.view_layer.objects.active = rig
    return rig


def set_fk(rig, value=1.0):
    rig.pose.bones["upper_arm_parent.L"]["IK_FK"] = value
    rig.update_tag()
    bpy.context.view_layer.update()


def shot(rig, stroke="arc_steady", width=1.1):
    """A perspective camera across the left arm and a recorded pen stroke in front of it, about as long
    as the arm (the arm turns and stretches a little to follow it)."""
    bones = rig.data.bones
    rest_as = np.array([bones["ORG-upper_arm.L"].head_local, bones["ORG-forearm.L"].head_local,
                        bones["ORG-hand.L"].head_local, bones["ORG-hand.L"].tail_local], dtype=np.float64)
    line_ws = R.rest_line_ws(rig, rest_as)
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, (0, 0, 1), tilt=0.2), orthographic=False,
                              frames=FRAMES)
    shape, delta_time = R.stroke_shape(stroke)
    points_ws = R.fitted_stroke_ws(cam, line_ws, shape, width_factor=width).astype(np.float32)
    U.add_stroke("Stroke", points_ws, delta_time)
    return cam, points_ws.astype(np.float64)


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[1], frames=FRAMES, **settings)


def rig_state(rig, keyed=()):
    """Everything of the rig a bake must leave alone: every bone's settings, every constraint (with its
    influence and target), every pose bone's rotation mode and (off the keyed bones) channels, the
    rig's custom properties (the IK/FK switches) and its drivers."""
    anim = rig.animation_data
    return {
        "bones": [(b.name, b.parent.name if b.parent else None, b.use_connect, b.inherit_scale,
                   b.use_inherit_rotation, b.use_local_location, tuple(b.head_local), tuple(b.tail_local))
                  for b in rig.data.bones],
        "constraints": [(pb.name, c.name, c.type, round(c.influence, 6), c.enabled, getattr(c, "subtarget", ""))
                        for pb in rig.pose.bones for c in pb.constraints],
        "modes": [(pb.name, pb.rotation_mode) for pb in rig.pose.bones],
        "channels": [(pb.name, tuple(pb.location), tuple(pb.rotation_quaternion), tuple(pb.rotation_euler),
                      tuple(pb.scale)) for pb in rig.pose.bones if pb.name not in keyed],
        "properties": [(pb.name, k, float(pb[k])) for pb in rig.pose.bones for k in pb.keys()
                       if isinstance(pb[k], (int, float))],
        "drivers": 0 if anim is None else len(anim.drivers),
    }


def keyed_bones(rig):
    return {R.bone_of(path) for path, _ in U.all_keys(rig)}


def visible_joints_vp(rig, cam, frames):
    """Blender's evaluation of the whole rig at each frame: the DEF joints projected into the view
    plane, (F, J, 2)."""
    ev = R.evaluate_frames(bpy.context.scene, rig, cam, frames)
    joints_as = R.joints_from(ev, DEF_JOINTS)
    out = []
    for f in range(len(frames)):
        m = ev["world_from_armature"][f]
        joints_ws = joints_as[f] @ m[:3, :3].T + m[:3, 3]
        out.append(R.to_view_plane(ev["world_from_camera"][f], joints_ws, orthographic=False))
    return np.array(out), ev["world_from_camera"]


def off_the_line(rig, cam, stroke_ws, summary):
    """Per frame and visible joint, its distance to the drawn line (the stroke's projection) and to the
    joint's target on the line of action, both over the stroke's projected length."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    joints_vp, cams = visible_joints_vp(rig, cam, frames)
    to_line, to_target = [], []
    for f in range(len(frames)):
        stroke_vp = R.to_view_plane(cams[f], stroke_ws, orthographic=False)
        size = R.polyline_length(stroke_vp)
        d, _ = R.locate_on_polyline(stroke_vp, R.arc_length_parameter(stroke_vp), joints_vp[f])
        to_line.append(d / size)
        to_target.append(np.linalg.norm(joints_vp[f] - summary.targets_vp[f], axis=1) / size)
    return np.array(to_line), np.array(to_target)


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
    before = rig_state(rig)
    with pytest.raises(U.addon("errors").BakeError) as info:
        bake(line, **settings)
    text = str(info.value)
    assert "\n" not in text
    for word in words:
        assert word in text, text
    assert rig_state(rig) == before
    assert keyed_bones(rig) == set()
    return text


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
