"""Hand-made rigs with constraints, built here in code (issue 12, point 4), baked in real Blender through
the installed extension and measured by Blender's own evaluation: the visible chain's joints, as the
depsgraph evaluates the whole rig, projected by the camera onto the drawn line.

- Puppet: controls on a visible collection drive deform bones on a hidden 'DEF' collection, the first
  through a full Child Of (inverse set at rest, so it follows rigidly), the others through Copy
  Transforms. Naming the deform chain bakes on the controls only.
- Stretchy: a Rigify-style spine whose DEF- bones copy a control each and Stretch To the next one (the
  last to a tip bone connected to the last control). Their joints are the controls' joints: baked on
  the controls, exactly.
- Game: a plain game-style chain `spine_01`..`spine_04` (connected deform bones, no controls, nothing
  hidden): baked on those bones themselves.
And the refusals when a Child Of or a Stretch To does not make the deform bone follow its control
exactly: one line naming the bone and the constraint, nothing changed.

Spaces: _as armature space, _ws world, _vp the camera's view plane (as rig_util projects).
"""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R

FRAMES = (1, 24)
EXACT = 0.005  # of the line's projected length
# The line's rest joints: along +Y, bending a little (armature space).
JOINTS_AS = [(0.0, 0.0, 1.0), (0.0, 0.5, 1.12), (0.0, 1.0, 1.16), (0.0, 1.45, 1.1), (0.0, 1.85, 0.98)]
CONTROLS = ["ctrl_0", "ctrl_1", "ctrl_2", "ctrl_3"]


def rig_state(rig, keyed=()):
    """Everything of the rig a bake must leave alone: every bone's settings and collections, every
    constraint's settings (Child Of's inverse, Stretch To's rest length), the pose bones' rotation modes
    and (off the keyed bones) channels, the bone collections' visibility, custom properties, drivers."""
    return R.rig_state(rig, keyed, every_setting=True)


keyed_bones = R.keyed_bones


def chain_specs(prefix, parent=None, connect_first=False):
    """Bone dicts prefix0..prefix3 through JOINTS_AS, each the connected child of the one before."""
    out = []
    for k in range(4):
        spec = dict(name=f"{prefix}{k}", head=JOINTS_AS[k], tail=JOINTS_AS[k + 1])
        if k > 0:
            spec.update(parent=f"{prefix}{k - 1}", connect=True)
        elif parent is not None:
            spec.update(parent=parent, connect=connect_first)
        out.append(spec)
    return out


def new_shot(bones):
    """A new scene with the armature Rig (object moved and turned), a perspective camera across it and a
    recorded pen stroke about as long as it (the chain turns and stretches a little to follow it)."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    rig = R.add_armature("Rig", bones, location=(0.3, -0.2, 0.1), rotation=(0.0, 0.0, 0.25))
    line_ws = R.rest_line_ws(rig, np.array(JOINTS_AS, dtype=np.float64))
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, (0, 0, 1), tilt=0.2), orthographic=False,
                              frames=FRAMES)
    shape, delta_time = R.stroke_shape("arc_steady")
    points_ws = R.fitted_stroke_ws(cam, line_ws, shape, width_factor=1.1).astype(np.float32)
    U.add_stroke("Stroke", points_ws, delta_time)
    bpy.context.view_layer.objects.active = rig
    return rig, cam, points_ws.astype(np.float64)


def collection(rig, name, bones, visible=True):
    coll = rig.data.collections.new(name)
    for b in bones:
        coll.assign(rig.data.bones[b])
    coll.is_visible = visible
    return coll


def copy_transforms(rig, owner, target):
    c = rig.pose.bones[owner].constraints.new('COPY_TRANSFORMS')
    c.target, c.subtarget = rig, target
    return c


def child_of(rig, owner, target, posed=False):
    """A Child Of with its inverse set as the panel's Set Inverse does (at the next evaluation), everything
    at rest or (posed) the target turned then (put back to rest afterwards: the owner is then offset)."""
    c = rig.pose.bones[owner].constraints.new('CHILD_OF')
    c.target, c.subtarget = rig, target
    pb = rig.pose.bones[target]
    if posed:
        pb.rotation_quaternion = (0.9, 0.3, 0.2, 0.1)
        bpy.context.view_layer.update()
    c.set_inverse_pending = True
    bpy.context.view_layer.update()
    pb.rotation_quaternion = (1, 0, 0, 0)
    bpy.context.view_layer.update()
    return c


def stretch_to(rig, owner, target):
    c = rig.pose.bones[owner].constraints.new('STRETCH_TO')
    c.target, c.subtarget = rig, target
    c.rest_length = rig.data.bones[owner].length
    return c


DEFORM = ["deform_0", "deform_1", "deform_2", "deform_3"]


def puppet(child_of_bone="deform_0", posed=False):
    """root, the controls ctrl_0..ctrl_3 under it (collection Controls, visible) and the deform chain
    deform_0..deform_3 with the same rest geometry under root (collection DEF, hidden): deform_k copies
    the transforms of ctrl_k, except child_of_bone, a Child Of of its control."""
    bones = [dict(name="root", head=(0, 0, 0), tail=(0, 0.4, 0))]
    bones += chain_specs("ctrl_", parent="root") + chain_specs("deform_", parent="root")
    rig, cam, stroke_ws = new_shot(bones)
    collection(rig, "Controls", ["root"] + CONTROLS)
    collection(rig, "DEF", DEFORM, visible=False)
    for k, name in enumerate(DEFORM):
        if name == child_of_bone:
            child_of(rig, name, f"ctrl_{k}", posed)
        else:
            copy_transforms(rig, name, f"ctrl_{k}")
    bpy.context.view_layer.update()
    return rig, cam, stroke_ws


SPINE = ["DEF-spine.000", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]


def stretchy(targets=("ctrl_1", "ctrl_2", "ctrl_3", "ctrl_tip")):
    """The controls ctrl_0..ctrl_3 and ctrl_tip (connected to ctrl_3's tail) and a DEF- spine with the
    same rest: DEF-spine.00k copies the transforms of ctrl_k and stretches to targets[k]."""
    tip = dict(name="ctrl_tip", head=JOINTS_AS[4], tail=(0.0, 2.05, 0.9), parent="ctrl_3", connect=True)
    bones = chain_specs("ctrl_") + [tip] + chain_specs("DEF-spine.00")
    rig, cam, stroke_ws = new_shot(bones)
    collection(rig, "Torso", CONTROLS + ["ctrl_tip"])
    collection(rig, "DEF", SPINE, visible=False)
    for k, name in enumerate(SPINE):
        copy_transforms(rig, name, f"ctrl_{k}")
        stretch_to(rig, name, targets[k])
    bpy.context.view_layer.update()
    return rig, cam, stroke_ws


GAME = ["spine_01", "spine_02", "spine_03", "spine_04"]


def game():
    """A game-style chain: pelvis, then spine_01 (free to travel) to spine_04 connected, every bone
    deforming, all on one visible collection; no constraints."""
    bones = [dict(name="pelvis", head=(0, -0.3, 0.95), tail=(0, -0.05, 0.98))]
    bones += [dict(name=name, head=JOINTS_AS[k], tail=JOINTS_AS[k + 1], parent=(GAME[k - 1] if k else "pelvis"),
                   connect=bool(k)) for k, name in enumerate(GAME)]
    rig, cam, stroke_ws = new_shot(bones)
    collection(rig, "Bones", ["pelvis"] + GAME)
    assert all(b.use_deform for b in rig.data.bones)
    return rig, cam, stroke_ws


def bake(line, **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=line[0], to_bone=line[-1], frames=FRAMES, **settings)


def off_the_line(rig, cam, stroke_ws, summary, line):
    """Blender's evaluation of the whole rig at each frame: per joint of the visible chain `line` (its
    bones' heads and the last tail), its distance to the drawn line (the stroke's projection) and to its
    target on the line of action, over the stroke's projected length; and how far the joints moved."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    ev = R.evaluate_frames(bpy.context.scene, rig, cam, frames)
    joints_as = R.joints_from(ev, [(b, "head") for b in line] + [(line[-1], "tail")])
    to_line, to_target, joints_vp = [], [], []
    for f in range(len(frames)):
        m = ev["world_from_armature"][f]
        joints_ws = joints_as[f] @ m[:3, :3].T + m[:3, 3]
        vp = R.to_view_plane(ev["world_from_camera"][f], joints_ws, orthographic=False)
        stroke_vp = R.to_view_plane(ev["world_from_camera"][f], stroke_ws, orthographic=False)
        size = R.polyline_length(stroke_vp)
        d, _ = R.locate_on_polyline(stroke_vp, R.arc_length_parameter(stroke_vp), vp)
        to_line.append(d / size)
        to_target.append(np.linalg.norm(vp - summary.targets_vp[f], axis=1) / size)
        joints_vp.append(vp)
    moved = np.linalg.norm(joints_vp[-1] - joints_vp[0], axis=1).max() / R.polyline_length(joints_vp[0])
    return np.array(to_line), np.array(to_target), moved


def baked_on_the_controls(rig, cam, stroke_ws, line, controls):
    before = rig_state(rig, keyed=controls)
    summary = bake(line)
    assert summary.chain == controls, summary.chain
    assert keyed_bones(rig) == set(controls)
    assert summary.changed_settings == {}
    assert any(f"keyed the controls {', '.join(controls)}" in n for n in summary.notes), summary.notes
    assert rig_state(rig, keyed=controls) == before
    to_line, to_target, moved = off_the_line(rig, cam, stroke_ws, summary, line)
    assert moved > 0.05, moved  # the chain really moves (it could not pass left at rest)
    assert to_target.max() < EXACT, to_target.max()
    assert to_line.max() < EXACT, to_line.max()
    return summary


def refused(rig, line, *words):
    return R.refused(rig, lambda: bake(line), *words, state=rig_state)


# --- Controls driving deform bones through Copy Transforms and Child Of ----------------------------------

def test_deform_chain_through_child_of_and_copy_transforms_bakes_on_the_controls():
    rig, cam, stroke_ws = puppet()
    # The Child Of follows rigidly: the deform bone sits on its control at rest (its inverse is set).
    assert rig.pose.bones["deform_0"].constraints[0].type == 'CHILD_OF'
    baked_on_the_controls(rig, cam, stroke_ws, DEFORM, CONTROLS)


def test_a_child_of_with_an_offset_is_refused():
    # Its inverse set while the control was turned: at rest the deform bone sits away from its control.
    rig, cam, stroke_ws = puppet(posed=True)
    refused(rig, DEFORM, "bone 'deform_0'", "'Child Of' (CHILD_OF of 'ctrl_0')", "offset")


def test_a_child_of_under_a_moving_parent_is_refused():
    # deform_2's parent deform_1 follows ctrl_1: the Child Of multiplies a pose that moves (a double
    # transform in Blender), so deform_2 does not follow ctrl_2 rigidly.
    rig, cam, stroke_ws = puppet(child_of_bone="deform_2")
    refused(rig, DEFORM, "bone 'deform_2'", "'Child Of' (CHILD_OF of 'ctrl_2')", "'deform_1'")


# --- A Stretch To spine ----------------------------------------------------------------------------------

def test_a_stretch_to_spine_bakes_on_the_controls_it_stretches_to():
    rig, cam, stroke_ws = stretchy()
    baked_on_the_controls(rig, cam, stroke_ws, SPINE, CONTROLS)


def test_a_stretch_to_that_skips_a_control_is_refused():
    rig, cam, stroke_ws = stretchy(targets=("ctrl_1", "ctrl_3", "ctrl_3", "ctrl_tip"))
    refused(rig, SPINE, "bone 'DEF-spine.001'", "'Stretch To' (STRETCH_TO of 'ctrl_3')", "not held")


def test_a_stretch_to_with_another_rest_length_is_refused():
    rig, cam, stroke_ws = stretchy()
    rig.pose.bones["DEF-spine.002"].constraints["Stretch To"].rest_length *= 1.2
    refused(rig, SPINE, "bone 'DEF-spine.002'", "'Stretch To' (STRETCH_TO of 'ctrl_3')", "rest length")


# --- A plain game-style rig --------------------------------------------------------------------------------

def test_a_game_rig_bakes_on_its_own_bones():
    rig, cam, stroke_ws = game()
    before = rig_state(rig, keyed=GAME)
    summary = bake(GAME)
    assert summary.chain == GAME, summary.chain
    assert keyed_bones(rig) == set(GAME)
    assert not any("keyed the controls" in n for n in summary.notes), summary.notes
    # Its own bones are keyed and (as on any plain chain) the children stop inheriting the stretch; the
    # rest of the rig is as it was.
    after = rig_state(rig, keyed=GAME)
    changed = {b for names in summary.changed_settings.values() for b in names}
    assert changed <= set(GAME[1:]), summary.changed_settings
    assert {k: v for k, v in after.items() if k != "bones"} == {k: v for k, v in before.items() if k != "bones"}
    to_line, to_target, moved = off_the_line(rig, cam, stroke_ws, summary, GAME)
    assert moved > 0.05, moved
    assert to_target.max() < EXACT, to_target.max()
    assert to_line.max() < EXACT, to_line.max()


# --- Controls in Euler and axis-angle rotation (issue 12, point 3: keep the rig's rotation modes) ------

MODES = {"ctrl_0": "XYZ", "ctrl_1": "ZXY", "ctrl_2": "AXIS_ANGLE", "ctrl_3": "YZX"}
MODE_PATHS = {"XYZ": "rotation_euler", "ZXY": "rotation_euler", "YZX": "rotation_euler",
              "AXIS_ANGLE": "rotation_axis_angle"}


@pytest.mark.parametrize("keys", ["every-frame", "sparse"])
def test_controls_in_euler_and_axis_angle_are_keyed_in_their_own_channels(keys):
    rig, cam, stroke_ws = puppet()
    for name, mode in MODES.items():
        rig.pose.bones[name].rotation_mode = mode
    before = rig_state(rig, keyed=CONTROLS)
    summary = bake(DEFORM, keys=keys)
    assert summary.chain == CONTROLS and summary.changed_settings == {}, summary.changed_settings
    assert rig_state(rig, keyed=CONTROLS) == before  # (the rotation modes among the settings)
    assert {name: rig.pose.bones[name].rotation_mode for name in MODES} == MODES
    # Each control's rotation keys are in its own mode's channels, and only there.
    rotation_paths = {}
    for fc in R.fcurves(rig):
        prop = fc.data_path.rsplit(".", 1)[1]
        if prop.startswith("rotation"):
            rotation_paths.setdefault(R.bone_of(fc.data_path), set()).add(prop)
    assert rotation_paths == {name: {MODE_PATHS[mode]} for name, mode in MODES.items()}, rotation_paths
    if keys == "sparse":
        counts = [len(fc.keyframe_points) for fc in R.fcurves(rig)]
        assert max(counts) < FRAMES[1] - FRAMES[0] + 1, counts
    # Blender's evaluation of the deform chain (through those channels) lies on the drawn line.
    to_line, to_target, moved = off_the_line(rig, cam, stroke_ws, summary, DEFORM)
    assert moved > 0.05, moved
    limit = EXACT if keys == "every-frame" else 0.02
    assert to_target.max() < limit, to_target.max()
    assert to_line.max() < limit, to_line.max()


def test_a_bone_in_axis_angle_elsewhere_in_the_rig_does_not_stop_a_bake():
    """(Reading the rig's rotation modes in bulk used to fail on AXIS_ANGLE, whose value is -1.)"""
    rig, cam, stroke_ws = game()
    rig.pose.bones["pelvis"].rotation_mode = 'AXIS_ANGLE'
    summary = bake(GAME)
    assert summary.chain == GAME
    assert rig.pose.bones["pelvis"].rotation_mode == 'AXIS_ANGLE'
