"""Never damage a rig (issue 12, point 1), in real Blender through the installed extension: a bake
refuses, with one line naming the bone and why, a body line holding a bone the rig moves itself (a
constraint that overrides it, an IK or Spline IK chain, a Rigify MCH-/ORG-/DEF- name, a hidden bone
collection, a driver), and then nothing of the rig or the file's animation changes. Constraints
that do not override bake, and so do bones the user allows."""

import os

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R

LINE = ("b0", "b2")  # b0 -> b1 -> b2 of the chain b0..b3; b3 hangs below the line


def camera_and_stroke():
    """An orthographic camera on +X and an arc stroke in the plane x = 0 (as in test_bad_input)."""
    U.add_camera(orthographic=True)
    y = np.linspace(-7, 7, 30)
    U.add_stroke("Stroke", np.column_stack([np.zeros_like(y), y, 3 - 0.1 * y ** 2]))


def build_shot():
    """The camera and stroke, a chain b0..b3 (y from 0 to 3.5) with Euler rotations (a bake would
    switch the line to quaternions) and no animation data; scene frames 1-48."""
    U.new_scene()
    camera_and_stroke()
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 3.5, 0)])
    for pb in arm.pose.bones:
        pb.rotation_mode = 'XYZ'
    return arm


def bake(from_bone=LINE[0], to_bone=LINE[1], **settings):
    return U.bake(stroke="Stroke", armature="Rig", from_bone=from_bone, to_bone=to_bone, frames=(1, 12), **settings)


def rig_state(arm):
    """Everything a bake could touch on the rig: the pose bones' channels and rotation modes, the
    bones' inherit settings, the constraints, the animation data and the file's actions."""
    anim = arm.animation_data
    return {
        "pose": [(pb.name, pb.rotation_mode, tuple(pb.location), tuple(pb.rotation_quaternion),
                  tuple(pb.rotation_euler), tuple(pb.rotation_axis_angle), tuple(pb.scale))
                 for pb in arm.pose.bones],
        "bones": [(b.name, b.inherit_scale, b.use_inherit_rotation, b.use_local_location) for b in arm.data.bones],
        "constraints": [(pb.name, c.name, c.type, round(c.influence, 6), c.enabled)
                        for pb in arm.pose.bones for c in pb.constraints],
        "animation": None if anim is None else (anim.action, len(anim.drivers), len(anim.nla_tracks)),
        "actions": sorted(a.name for a in bpy.data.actions),
    }


def refused(arm, *words, **settings):
    """Bakes, expects a BakeError; returns its text after checking it is one line and the rig and the
    file's animation are as they were."""
    before = rig_state(arm)
    with pytest.raises(U.addon("errors").BakeError) as info:
        bake(**settings)
    text = str(info.value)
    assert "\n" not in text
    for word in words:
        assert word in text, text
    assert rig_state(arm) == before
    return text


def baked(arm, **settings):
    summary = bake(**settings)
    keyed = {p for p, _ in U.all_keys(arm)}
    for name in summary.chain:
        assert arm.pose.bones[name].path_from_id("rotation_quaternion") in keyed
    return summary


# --- Constraints that override ----------------------------------------------------------------------

def _empty(name="Target"):
    obj = bpy.data.objects.new(name, None)
    obj.location = (0, 1, 1)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _curve():
    data = bpy.data.curves.new("Path", 'CURVE')
    data.dimensions = '3D'
    spline = data.splines.new('POLY')
    spline.points.add(1)
    spline.points[1].co = (0, 3, 1, 1)
    obj = bpy.data.objects.new("Path", data)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _mesh():
    data = bpy.data.meshes.new("Ground")
    data.from_pydata([(0, -5, -1), (0, 5, -1), (1, 0, -1)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("Ground", data)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _other_armature():
    return U.add_chain("Other", [(0, 0, 5), (0, 1, 5)])


def add_constraint(bone, kind, influence=1.0):
    """A constraint of `kind` on a pose bone of Rig, with a target of the right sort where it takes one
    (the trackers' clips and the cache file are left empty: the constraint is there all the same)."""
    arm = bpy.data.objects["Rig"]
    c = arm.pose.bones[bone].constraints.new(kind)
    if kind in {"FOLLOW_PATH", "CLAMP_TO", "SPLINE_IK"}:
        c.target = _curve()
    elif kind in {"SHRINKWRAP", "GEOMETRY_ATTRIBUTE"}:
        c.target = _mesh()
    elif kind == "ARMATURE":
        target = c.targets.new()
        target.target, target.subtarget = _other_armature(), "b0"
    elif kind == "ACTION":
        c.target, c.action = _empty(), bpy.data.actions.new("Pose")
    elif hasattr(c, "target"):
        c.target = _empty()
    c.influence = influence
    return c


KINDS = ["COPY_TRANSFORMS", "CHILD_OF", "ARMATURE", "STRETCH_TO", "DAMPED_TRACK", "TRACK_TO", "LOCKED_TRACK",
         "TRANSFORM", "ACTION", "FOLLOW_PATH", "CLAMP_TO", "SHRINKWRAP", "PIVOT", "FLOOR", "OBJECT_SOLVER",
         "FOLLOW_TRACK", "TRANSFORM_CACHE", "CAMERA_SOLVER", "GEOMETRY_ATTRIBUTE"]
FULL_ONLY = ["COPY_ROTATION", "COPY_LOCATION", "COPY_SCALE"]


def known(kind):
    if kind not in bpy.types.Constraint.bl_rna.properties["type"].enum_items.keys():
        pytest.skip(f"Blender {bpy.app.version_string} has no {kind} constraint")


@pytest.mark.parametrize("kind", KINDS + FULL_ONLY)
def test_an_overriding_constraint_on_a_line_bone_is_refused(kind):
    known(kind)
    arm = build_shot()
    c = add_constraint("b1", kind, influence=1.0 if kind in FULL_ONLY else 0.3)
    text = refused(arm, f"bone 'b1' is driven by its constraint {c.name!r} ({kind})", "--allow-bone b1")
    assert text.startswith("bone 'b1'")


def test_a_constraint_on_a_bone_off_the_line_is_no_matter():
    arm = build_shot()
    add_constraint("b3", "COPY_TRANSFORMS")
    baked(arm)


@pytest.mark.parametrize("kind", ["IK", "SPLINE_IK"])
def test_a_chain_from_a_bone_below_the_line_covering_a_line_bone_is_refused(kind):
    arm = build_shot()
    c = add_constraint("b3", kind)
    c.chain_count = 2  # b3 and b2
    if kind == "IK":
        c.target = _empty()
    refused(arm, f"bone 'b2' is in the chain of the constraint {c.name!r} ({kind}) on bone 'b3'")
    c.chain_count = 1  # b3 alone: the line is free again
    baked(arm)


def test_an_ik_on_a_line_bone_refuses_it_and_the_bones_its_chain_goes_up_through():
    arm = build_shot()
    c = add_constraint("b2", "IK")
    c.chain_count = 2  # b2 and b1
    refused(arm, "bone 'b1' is in the chain of the constraint 'IK' (IK) on bone 'b2'", "(and 1 more: b2)")


def test_an_ik_chain_to_the_root_names_the_first_line_bone():
    arm = build_shot()
    c = add_constraint("b3", "IK")
    c.chain_count = 0
    refused(arm, "bone 'b0' is in the chain of the constraint 'IK' (IK) on bone 'b3'", "(and 2 more: b1, b2)")


@pytest.mark.parametrize("prefix, kind", [("MCH-", "mechanism"), ("ORG-", "original"), ("DEF-", "deform")])
def test_rigify_mechanism_original_and_deform_names_are_refused(prefix, kind):
    arm = build_shot()
    arm.data.bones["b1"].name = prefix + "b1"
    refused(arm, f"bone '{prefix}b1' is a Rigify {kind} bone ({prefix})", f"--allow-bone {prefix}b1")
    baked(arm, allow_bones=(prefix + "b1",))


def test_a_bone_only_on_hidden_collections_is_refused():
    arm = build_shot()
    collections = arm.data.collections
    mechanism = collections.new("Mechanism")
    mechanism.assign(arm.data.bones["b1"])
    mechanism.is_visible = False
    refused(arm, "bone 'b1' is only on the hidden bone collection 'Mechanism'")
    # Shown itself but nested in a hidden collection: still hidden.
    parent = collections.new("Rig Parts")
    mechanism.parent = parent
    mechanism.is_visible, parent.is_visible = True, False
    refused(arm, "bone 'b1' is only on the hidden bone collection 'Mechanism'")
    # Also on a shown collection: the animator sees it.
    parent.is_visible = True
    mechanism.is_visible = False
    collections.new("Body").assign(arm.data.bones["b1"])
    baked(arm)


@pytest.mark.parametrize("name", ["b1", 'say "hi"] \\'])
def test_a_driven_transform_channel_is_refused(name):
    """Also under a name Blender escapes in the driver's data path."""
    arm = build_shot()
    arm.data.bones["b1"].name = name
    fc = arm.pose.bones[name].driver_add("rotation_euler", 2)
    fc.driver.expression = "0.25"
    refused(arm, f"bone {name!r} has a driver on its rotation_euler[2]")
    arm.pose.bones[name].driver_remove("rotation_euler", 2)
    arm.pose.bones[name].driver_add("location", 0).driver.expression = "0.0"
    arm.pose.bones["b2"].driver_add("ik_stretch")  # not a transform channel: no matter
    refused(arm, f"bone {name!r} has a driver on its location[0]")
    arm.pose.bones[name].driver_remove("location", 0)
    baked(arm)


def test_a_driven_constraint_switch_counts_as_acting():
    """Rigify switches IK/FK and parents by driving constraints' influence: a Copy Rotation at 0.5
    bakes, but not once a driver sets its influence (it may be 1 at any time)."""
    arm = build_shot()
    c = add_constraint("b1", "COPY_ROTATION", influence=0.5)
    baked(arm)
    arm = build_shot()
    c = add_constraint("b1", "COPY_ROTATION", influence=0.5)
    fc = c.driver_add("influence")
    fc.driver.expression = "0.5"
    refused(arm, f"bone 'b1' is driven by its constraint {c.name!r} (COPY_ROTATION)")


# --- What still bakes ------------------------------------------------------------------------------

@pytest.mark.parametrize("setup", ["limit-rotation", "copy-rotation-half", "muted-copy-transforms",
                                   "copy-transforms-at-zero", "maintain-volume"])
def test_constraints_that_do_not_override_still_bake(setup):
    arm = build_shot()
    if setup == "limit-rotation":
        add_constraint("b1", "LIMIT_ROTATION")
    elif setup == "copy-rotation-half":
        add_constraint("b1", "COPY_ROTATION", influence=0.5)
    elif setup == "muted-copy-transforms":
        add_constraint("b1", "COPY_TRANSFORMS").enabled = False
    elif setup == "copy-transforms-at-zero":
        add_constraint("b1", "COPY_TRANSFORMS", influence=0.0)
    else:
        add_constraint("b1", "MAINTAIN_VOLUME")
    summary = baked(arm)
    assert summary.chain == ["b0", "b1", "b2"]


def test_allowed_bones_bake_and_are_changed_as_any_other():
    arm = build_shot()
    add_constraint("b1", "COPY_TRANSFORMS")
    add_constraint("b2", "CHILD_OF")
    refused(arm, "bone 'b1'", "(and 1 more: b2)", allow_bones=())
    refused(arm, "bone 'b2' is driven by its constraint 'Child Of' (CHILD_OF)", allow_bones=("b1",))
    summary = baked(arm, allow_bones=("b1", "b2"))
    assert arm.pose.bones["b1"].rotation_mode == 'QUATERNION' and arm.data.bones["b1"].inherit_scale == 'NONE'
    assert summary.changed_settings["inherit_scale=NONE"] == ["b1", "b2"]


def test_an_allowed_bone_the_armature_lacks_is_refused():
    arm = build_shot()
    refused(arm, "armature 'Rig' has no bone named 'b9' (in the bones allowed to be keyed)", allow_bones=("b9",))


# --- The command line ------------------------------------------------------------------------------

def save(name):
    path = os.path.join(U.tmp_dir(), f"{name}-{os.getpid()}-{len(os.listdir(U.tmp_dir()))}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


BAKE = ["bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "b0:b2", "--frames", "1:12"]


def test_the_command_line_refuses_in_one_line_and_leaves_the_file_untouched():
    build_shot()
    add_constraint("b1", "COPY_TRANSFORMS")
    shot = save("refused")
    before = U.digest(shot)
    r = U.run_command(shot, *BAKE)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(errors) == 1, r.stderr
    assert errors[0].startswith("spacetime_sketch: error: bone 'b1' is driven by its constraint "
                                "'Copy Transforms' (COPY_TRANSFORMS): "), r.stderr
    assert "--allow-bone b1" in errors[0]
    assert U.digest(shot) == before


def test_allow_bone_on_the_command_line_lets_the_bake_through():
    build_shot()
    add_constraint("b1", "COPY_TRANSFORMS")
    add_constraint("b2", "DAMPED_TRACK")
    shot = save("allowed")
    r = U.run_command(shot, *BAKE, "--allow-bone", "b1")
    assert r.returncode == 1 and "bone 'b2' is driven by its constraint 'Damped Track'" in r.stderr, r.stderr
    r = U.run_command(shot, *BAKE, "--allow-bone", "b1", "--allow-bone", "b2")
    assert r.returncode == 0, r.stderr
    bpy.ops.wm.open_mainfile(filepath=shot)
    keys = U.all_keys(bpy.data.objects["Rig"])
    assert len(keys[('pose.bones["b1"].rotation_quaternion', 0)]) == 12


# --- The bug: a Rigify rig's FK spine ----------------------------------------------------------------

def generated_human_rig():
    """The rig Rigify generates from its Human metarig (headless), a camera and a stroke. Its face
    is left out: it plays no part in the spine, and takes 50 of the 54 s the Human takes to generate."""
    U.new_scene()
    rig = R.generate_rigify("armature_human_metarig_add", make_active=False, without_face=True)
    camera_and_stroke()
    return rig


def test_regression_rigify_fk_spine_keyed_its_mch_bones():
    """`--chain spine_fk:spine_fk.003` on the Human rig went through MCH-spine..MCH-spine.003 (driven
    by Copy Transforms), keyed them and set them to Inherit Scale None. Now it bakes on the controls
    only (torso and the FK controls: see test_rigify_spine), no MCH/ORG/DEF bone keyed, no setting
    changed; with hips posed (the links then move) it is refused, naming hips and the link."""
    rig = generated_human_rig()
    settings = [(b.name, b.inherit_scale, b.use_inherit_rotation, b.use_local_location) for b in rig.data.bones]
    summary = bake(from_bone="spine_fk", to_bone="spine_fk.003")
    keyed = {R.bone_of(p) for p, _ in U.all_keys(rig)}
    assert keyed == {"torso", "spine_fk", "spine_fk.001", "spine_fk.002", "spine_fk.003"}, keyed
    assert summary.changed_settings == {}
    assert [(b.name, b.inherit_scale, b.use_inherit_rotation, b.use_local_location) for b in rig.data.bones] == settings
    bpy.data.actions.remove(rig.animation_data.action)
    rig.pose.bones["hips"].rotation_quaternion = (0.98, 0.2, 0.0, 0.0)
    refused(rig, "bone 'hips' is posed", "'MCH-spine", from_bone="spine_fk", to_bone="spine_fk.003")
