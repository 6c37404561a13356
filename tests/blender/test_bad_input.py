"""Bad input gets one line naming the problem and leaves the .blend as it was (byte for byte), run
headless as a render farm would; bone names Blender must escape in data paths bake like any other;
the body line from the bones selected in pose mode, of one armature."""

import os

import bpy
import numpy as np
import pytest

import blender_util as U

BAKE = ["bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", "b0:b2"]


run, digest = U.run_command, U.digest


def build_shot(names=("b0", "b1", "b2", "b3")):
    """An arc stroke in the plane x = 0 seen from +X, a chain of bones with the given names (y from 0
    to 3.5), keys on the armature object; scene frames 1-48."""
    U.new_scene()
    U.add_camera(orthographic=True)
    n = 30
    y = np.linspace(-7, 7, n)
    U.add_stroke("Stroke", np.column_stack([np.zeros(n), y, 3 - 0.1 * y ** 2]))
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 3.5, 0)])
    for bone, name in zip(list(arm.data.bones), names):
        bone.name = name
    arm.keyframe_insert("location", frame=2)
    return arm


def save(name):
    path = os.path.join(U.tmp_dir(), f"{name}-{os.getpid()}-{len(os.listdir(U.tmp_dir()))}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def edit_mode():
    arm = bpy.data.objects["Rig"]
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')


def layer_state(state):
    def mutate():
        setattr(bpy.data.objects["Stroke"].data.layers["Lines"], state, True)
    return mutate


def camera_through_the_stroke():
    """A perspective camera at (0, 0, 3) looking along +Y: the stroke (y from -7 to 7) runs through
    its plane, half of it behind."""
    cam = bpy.data.objects["Camera"]
    cam.data.type = 'PERSP'
    cam.location, cam.rotation_euler = (0, 0, 3), (np.pi / 2, 0, 0)


@pytest.mark.parametrize("mutate, args, message", [
    (edit_mode, [], "armature 'Rig' is in edit mode: leave edit mode first"),
    (layer_state("hide"), [], "layer 'Lines' of 'Stroke' is hidden: show it, or make another layer active"),
    (layer_state("lock"), [], "layer 'Lines' of 'Stroke' is locked: unlock it, or make another layer active"),
    (camera_through_the_stroke, [], "the stroke of 'Stroke' reaches behind camera 'Camera' (point 0 at depth -7"),
    (None, ["--frames", "10:5"], "the frame range 10-5 is empty or reversed"),
    (None, ["--frames", "0:30"], "the frame range 0-30 goes outside the scene's frames 1-48"),
    (None, ["--frames", "40:60"], "the frame range 40-60 goes outside the scene's frames 1-48"),
    (None, ["--chain", "b0:b9"], "armature 'Rig' has no bone named 'b9'"),
    (None, ["--chain", "nope:b2"], "armature 'Rig' has no bone named 'nope'"),
], ids=["edit-mode", "hidden-layer", "locked-layer", "camera-at-the-stroke", "reversed", "before-the-scene",
        "after-the-scene", "no-tip", "no-root"])
def test_bad_input_is_one_line_and_the_file_stays_as_it_was(mutate, args, message):
    build_shot()
    if mutate is not None:
        mutate()
    shot = save("bad")
    before = digest(shot)
    words = dict(zip(BAKE[1::2], BAKE[2::2]))
    words.update(zip(args[::2], args[1::2]))
    r = run(shot, "bake", *[w for kv in words.items() for w in kv])
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("spacetime_sketch: error: ") and message in errors[0], r.stderr
    assert digest(shot) == before


def test_the_camera_check_uses_the_view_at_every_frame():
    """A camera that flies through the stroke at frame 30 only: the message names that frame."""
    build_shot()
    cam = bpy.data.objects["Camera"]
    cam.data.type = 'PERSP'
    cam.keyframe_insert("location", frame=1)
    cam.location = (-5, 0, 0)  # looking along -X from x = -5: the stroke (x = 0) is behind it
    cam.keyframe_insert("location", frame=30)
    with pytest.raises(U.addon("errors").BakeError) as info:
        U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2",
                                              frames=(1, 40))
    text = str(info.value)
    assert "\n" not in text and "camera 'Camera'" in text and "move the camera back" in text
    frame = int(text.split(" at frame ")[1].split(";")[0])
    assert 20 <= frame <= 40 and "at depth -5 " in text  # the camera is past the stroke from about frame 20
    assert bpy.data.objects["Rig"].animation_data.action.name == "RigAction"  # nothing written
    assert len(U.all_keys(bpy.data.objects["Rig"])) == 3


def test_a_layer_in_a_hidden_or_locked_group_is_refused():
    build_shot()
    gp = bpy.data.objects["Stroke"]
    group = gp.data.layer_groups.new("Sketches")
    layer = gp.data.layers.new("Inside", layer_group=group)
    points = np.column_stack([np.zeros(5), np.linspace(-5, 5, 5), np.ones(5)]).astype(np.float32)
    drawing = layer.frames.new(1).drawing
    drawing.add_strokes([len(points)])
    drawing.attributes["position"].data.foreach_set("vector", points.ravel())
    gp.data.layers.active = layer
    request = dict(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 10))
    for state, verb in (("hide", "hidden"), ("lock", "locked")):
        setattr(group, state, True)
        with pytest.raises(U.addon("errors").BakeError,
                           match=f"layer 'Inside' of 'Stroke' is in the {verb} layer group 'Sketches'"):
            U.bake(**request)
        setattr(group, state, False)
    U.bake(**request)  # shown and unlocked: it bakes


NAMES = ['spine.001', 'say "hi"', 'arm[0]', 'back\\slash']


def joints_over(names, frames):
    scene = bpy.context.scene
    arm = bpy.data.objects["Rig"]
    return np.array([U.evaluated_joints_ws(scene, arm, names[:3], f) for f in range(frames[0], frames[1] + 1)])


def test_bone_names_blender_escapes_bake_like_any_other():
    """Quotes, dots, brackets and backslashes: the F-curves' data paths resolve, and Blender's
    evaluation of the rig is the same as for plain names."""
    frames = (1, 30)
    build_shot()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=frames)
    plain = joints_over(["b0", "b1", "b2"], frames)

    arm = build_shot(NAMES)
    rest = U.evaluated_joints_ws(bpy.context.scene, arm, NAMES[:3], 1)
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone=NAMES[0], to_bone=NAMES[2],
                                                    frames=frames)
    assert summary.chain == NAMES[:3]
    keyed = U.all_keys(arm)
    for (path, index) in keyed:
        if path.startswith("pose.bones"):
            owner, prop = path.rsplit(".", 1)
            assert arm.path_resolve(owner).name in NAMES[:3], path
    assert {arm.path_resolve(p.rsplit(".", 1)[0]).name for p, _ in keyed if p.startswith("pose")} == set(NAMES[:3])
    weird = joints_over(NAMES, frames)
    np.testing.assert_allclose(weird, plain, atol=1e-5)
    assert np.abs(weird - rest).max() > 1.0  # the pose changes: the keys drive the bones


def test_bone_names_blender_escapes_bake_from_the_command_line():
    build_shot(NAMES)
    shot = save("names")
    r = run(shot, "bake", "--stroke", "Stroke", "--armature", "Rig", "--chain", f"{NAMES[0]}:{NAMES[2]}",
            "--frames", "1:20")
    assert r.returncode == 0, r.stderr
    bpy.ops.wm.open_mainfile(filepath=shot)
    arm = bpy.data.objects["Rig"]
    quaternion_path = arm.pose.bones[NAMES[1]].path_from_id("rotation_quaternion")
    assert '\\"' in quaternion_path and len(U.all_keys(arm)[(quaternion_path, 0)]) == 20


# --- The body line from the selection ---------------------------------------------------------------

def select_bones(selected, active=None):
    """Pose mode on every armature of the scene, with exactly the given (object, bone) pairs selected."""
    arms = [o for o in bpy.context.scene.objects if o.type == 'ARMATURE']
    for o in bpy.context.scene.objects:
        o.select_set(o in arms)
    bpy.context.view_layer.objects.active = arms[0]
    bpy.ops.object.mode_set(mode='POSE')
    assert all(o.mode == 'POSE' for o in arms)
    for o in arms:
        for pb in o.pose.bones:
            target = pb if bpy.app.version >= (5, 0, 0) else pb.bone
            target.select = (o.name, pb.name) in selected
    if active is not None:
        obj = bpy.data.objects[active[0]]
        bpy.context.view_layer.objects.active = obj
        obj.data.bones.active = obj.data.bones[active[1]]


def chain_from_selection():
    return U.addon("selection").chain_from_selection(bpy.context)


def test_chain_from_two_selected_bones_of_one_armature():
    build_shot()
    U.add_chain("Other", [(0, 0, 5), (0, 1, 5), (0, 2, 5)])
    select_bones({("Rig", "b2"), ("Rig", "b0")})
    assert chain_from_selection() == ("Rig", "b0", "b2")   # the ancestor first, whichever is active
    select_bones({("Rig", "b2"), ("Rig", "b0")}, active=("Rig", "b0"))
    assert chain_from_selection() == ("Rig", "b0", "b2")
    select_bones({("Other", "b1"), ("Other", "b0")}, active=("Other", "b1"))
    assert chain_from_selection() == ("Other", "b0", "b1")


def test_chain_from_selection_without_ancestry_ends_at_the_active_bone():
    arm = build_shot()
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    side = arm.data.edit_bones.new("side")
    side.head, side.tail = (0, 1, 0), (1, 1, 0)
    side.parent = arm.data.edit_bones["b0"]
    bpy.ops.object.mode_set(mode='OBJECT')
    select_bones({("Rig", "b2"), ("Rig", "side")}, active=("Rig", "side"))
    assert chain_from_selection() == ("Rig", "b2", "side")
    select_bones({("Rig", "b2"), ("Rig", "side")}, active=("Rig", "b2"))
    assert chain_from_selection() == ("Rig", "side", "b2")


@pytest.mark.parametrize("selected, message", [
    ({("Rig", "b1"), ("Other", "b0")},
     "bones 'b1' and 'b0' are in different armatures 'Rig' and 'Other': pick two bones of one armature"),
    ({("Rig", "b1"), ("Rig", "b2"), ("Other", "b0")}, "select one bone or two bones, 3 are selected"),
    (set(), "select one bone or two bones (in pose mode), 0 are selected"),
])
def test_chain_from_selection_refuses_anything_but_one_or_two_bones_of_one_armature(selected, message):
    build_shot()
    U.add_chain("Other", [(0, 0, 5), (0, 1, 5), (0, 2, 5)])
    select_bones(selected)
    with pytest.raises(U.addon("errors").BakeError) as info:
        chain_from_selection()
    text = str(info.value)
    if "different armatures" in message:  # either bone may come first
        assert text in {message, message.replace("'b1' and 'b0'", "'b0' and 'b1'")
                        .replace("'Rig' and 'Other'", "'Other' and 'Rig'")}, text
    else:
        assert text == message


def test_chain_from_selection_of_one_bone_is_that_bone_alone():
    build_shot()
    select_bones({("Rig", "b1")})
    assert chain_from_selection() == ("Rig", "b1", "b1")


def test_chain_from_selection_in_object_mode_is_none_selected():
    build_shot()
    assert bpy.context.mode == 'OBJECT'
    with pytest.raises(U.addon("errors").BakeError, match=r"0 are selected"):
        chain_from_selection()
