"""Quick Start finds the spine (issue 20, point 1), headless, through the installed extension: on
Rigify's metarigs (Human, Wolf, Cat, Horse, Bird, Shark, as Rigify adds them: every bone selected
in pose mode, a face or other bone active) and on the rigs generated from them (their face rigs
left out, as in test_rigify_characters: they take most of the generation time and play no part
here), with nothing selected, with every bone selected and with a hidden active bone, the motion
Quick Start makes runs along the spine: on a metarig from the tail's tip (the hips without a tail)
to the head, on a generated rig along the torso's spine by its FK controls (the line a space-time
curve can drive). On a plain rig, the longest chain by length among the shown bones. A first
stroke drawn on the Path layer then bakes with the body on it (the Wolf metarig, the generated
Basic Human), by Blender's evaluation."""

import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R
import sketch_util as S

quick = U.addon("quick")
spine_mod = U.addon("spine")
resolve_body_line = U.addon("chain").resolve_body_line

KINDS = ["human", "wolf", "cat", "horse", "bird", "shark"]
# The metarigs' spines as Rigify 5.2 and 4.3 ship them (looked at bone by bone): the tail's tip
# (Wolf, Shark and Bird number their tails spine.000 upwards from the tip, Cat and Horse name them
# tail.*), or the hips on the Human, to the head.
METARIG_LINES = {"human": ("spine", "spine.006"), "wolf": ("spine", "spine.011"), "cat": ("tail.004", "spine.006"),
                 "horse": ("tail.005", "head"), "bird": ("spine", "head"), "shark": ("spine", "spine.007")}
STATES = ["as added", "nothing selected", "hidden active", "object mode"]
FRAMES = (1, 48)


def holder(pose_bone):
    """Where selection and hiding live: the pose bone in 5.0+, its Bone before."""
    return pose_bone if hasattr(pose_bone, "hide") else pose_bone.bone


def set_state(arm, state):
    """The armature in pose mode as `state` says (its selection as the metarig or rig came otherwise)."""
    bpy.context.view_layer.objects.active = arm
    if state == "object mode":
        bpy.ops.object.mode_set(mode='OBJECT')
        return
    bpy.ops.object.mode_set(mode='POSE')
    if state == "as added":
        return
    active = arm.data.bones.active
    if active is None:  # (a generated rig comes with none: the deepest shown bone, as a click leaves it)
        shown = [b for b in arm.pose.bones
                 if not holder(b).hide and any(c.is_visible for c in b.bone.collections)]
        deepest = max(shown, key=lambda b: (len(b.parent_recursive), b.name))
        active = arm.data.bones[deepest.name]
        arm.data.bones.active = active
    for pb in arm.pose.bones:
        holder(pb).select = False
    if state == "hidden active":
        holder(arm.pose.bones[active.name]).hide = True
    elif state == "every bone selected":
        for pb in arm.pose.bones:
            holder(pb).select = True


def new_scene():
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    scene.frame_current = FRAMES[0]
    U.add_camera()
    return scene


def quick_start(arm):
    """The operator on the active armature: the motion it made, its (From, To)."""
    before = {m.name for m in arm.spacetime_sketch.motions}
    assert bpy.ops.spacetime_sketch.quick_start() == {'FINISHED'}
    (item,) = [m for m in arm.spacetime_sketch.motions if m.name not in before]
    return item, (item.from_bone, item.to_bone)


def line_of(arm, first, last):
    return resolve_body_line({b.name: b.parent.name if b.parent else None for b in arm.data.bones}, first, last)[0]


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("kind", KINDS)
def test_on_a_metarig_quick_start_takes_the_spine_from_the_tail_tip_to_the_head(kind, state):
    new_scene()
    arm = R.add_metarig(kind)
    if state == "as added":  # (what was seen: every bone selected, a bone off the spine active)
        bpy.ops.object.mode_set(mode='POSE')
        assert len(bpy.context.selected_pose_bones) == len(arm.pose.bones) > 30
        assert bpy.context.active_pose_bone.name not in line_of(arm, *METARIG_LINES[kind])
    set_state(arm, state)
    if state in ("nothing selected", "hidden active"):
        assert not bpy.context.selected_pose_bones
    item, line = quick_start(arm)
    assert line == METARIG_LINES[kind], line
    bones = line_of(arm, *line)
    # Along the spine: every bone of it shown, none of the face, a limb or a finger.
    parts = R.rigify_parts(arm)
    (spine,) = parts["spines.basic_spine"]
    assert set(spine) <= set(bones)
    assert not {b for kind_, chains in parts.items() if not kind_.startswith("spines.") for c in chains for b in c} \
        & set(bones)


def test_the_report_says_which_line_and_how_to_pick_another(capfd):
    new_scene()
    arm = R.add_metarig("wolf")
    bpy.ops.object.mode_set(mode='POSE')
    capfd.readouterr()
    quick_start(arm)
    # (headless, Blender prints the operator's reports)
    (report,) = [line for line in capfd.readouterr().out.splitlines() if "Quick Start:" in line]
    assert report.startswith("Info: Quick Start: motion 'spine-spine.011' (Live): body line spine to spine.011 (the "
                             "metarig's spine, from the tail's tip to the head; to pick another line, select its two "
                             "end bones in pose mode and press Quick Start again); "), report
    # Two bones selected: that line, said without the hint.
    set_state(arm, "nothing selected")
    for name in ("thigh.L", "toe.L"):
        holder(arm.pose.bones[name]).select = True
    item, line = quick_start(arm)
    assert line == ("thigh.L", "toe.L")
    (report,) = [line for line in capfd.readouterr().out.splitlines() if "Quick Start:" in line]
    assert "body line thigh.L to toe.L (the two selected bones); " in report, report
    # Three of them: refused in one line, nothing made.
    set_state(arm, "nothing selected")
    for name in ("thigh.L", "shin.L", "toe.L"):
        holder(arm.pose.bones[name]).select = True
    count = len(arm.spacetime_sketch.motions)
    with pytest.raises(RuntimeError, match=r"select two bones .*\(3 are selected\)"):
        bpy.ops.spacetime_sketch.quick_start()
    assert len(arm.spacetime_sketch.motions) == count


def generated(kind):
    new_scene()
    rig = R.generate_rigify(f"armature_{kind}_metarig_add", without_face=True)
    (chain,) = R.rigify_parts(bpy.data.objects["Metarig"])["spines.basic_spine"]
    return rig, chain


def fk(name):  # Rigify's FK control of a spine bone: spine.004 -> spine_fk.004
    base, dot, number = name.partition(".")
    return f"{base}_fk{dot}{number}"


@pytest.mark.parametrize("state", ["object mode", "every bone selected", "hidden active"])
@pytest.mark.parametrize("kind", KINDS)
def test_on_a_generated_rig_quick_start_takes_the_torso_spine_by_its_controls(kind, state):
    rig, chain = generated(kind)
    set_state(rig, state)
    item, line = quick_start(rig)
    assert line == (fk(chain[0]), fk(chain[-1])), (line, chain)
    # The bake's line: the DEF spine, carried by those controls (solved as Rigify's spine).
    solved = spine_mod.resolve(rig, *line)
    assert solved is not None and solved.visible == ["DEF-" + b for b in chain], solved and solved.visible
    assert all(not b.startswith(("DEF-", "ORG-", "MCH-")) for b in line)


def test_on_a_plain_rig_quick_start_takes_the_longest_chain_by_length_among_shown_bones():
    new_scene()
    # A body of 3 long bones and a tail of 6 short ones (more bones, less length) off the root.
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 0, 1.0), (0, 0, 2.0), (0, 0, 3.0)])
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    edit = arm.data.edit_bones
    parent = edit["b0"]
    for k in range(6):
        bone = edit.new(f"tail.{k}")
        bone.head, bone.tail = (0, 0.2 * k, 0), (0, 0.2 * (k + 1), 0)
        bone.parent, bone.use_connect = parent, k > 0
        parent = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    item, line = quick_start(arm)
    assert line == ("b0", "b2")
    # b2 hidden: b0 and b1 (2 long) are shorter than b0 and the tail (1 + 1.2).
    U.pose_mode_with(arm, set(), active="b2")
    holder(arm.pose.bones["b2"]).hide = True
    item, line = quick_start(arm)
    assert line == ("b0", "tail.5"), line
    # One bone selected: the longest chain down from it.
    U.pose_mode_with(arm, {"tail.2"}, active="b2")
    item, line = quick_start(arm)
    assert line == ("tail.2", "tail.5")


# --- A first stroke baked, the body on it --------------------------------------------------------------

def joints_ws(arm, bones, frame):
    """Blender's evaluation at `frame`: the heads and tails of `bones` (world space)."""
    bpy.context.scene.frame_set(frame)
    m = np.array(arm.matrix_world)
    p = arm.pose.bones
    points = np.array([tuple(p[b].head) for b in bones] + [tuple(p[b].tail) for b in bones])
    return points @ m[:3, :3].T + m[:3, 3]


def draw_and_bake(arm, item, deform):
    """A stroke across the body (the rest line's joints `deform`, from the side) drawn on the motion's
    Path layer, Live's bake: the camera and the stroke."""
    rest_as = np.array([arm.data.bones[b].head_local for b in deform] + [arm.data.bones[deform[-1]].tail_local])
    m = np.array(arm.matrix_world)
    rest = rest_as @ m[:3, :3].T + m[:3, 3]
    scene = bpy.context.scene
    bpy.data.objects.remove(scene.camera)
    cam = R.add_fitted_camera(rest, (-1.0, 0.0, 0.0), orthographic=False, frames=FRAMES)
    item.camera = cam
    shape, _ = R.stroke_shape("wave")
    stroke = R.fitted_stroke_ws(cam, rest, shape, width_factor=2.5)
    gp = item.layers[0].stroke
    S.draw(gp.name, "Path", FRAMES[0], stroke)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = gp
    gp.data.layers.active = gp.data.layers["Path"]
    item.behavior = 'path'
    assert bpy.ops.spacetime_sketch.live_bake() == {'FINISHED'}
    assert item.live_error == "", item.live_error
    return cam, stroke


def off_the_stroke(arm, cam, stroke, bones):
    """Per frame, the joints' largest distance to the stroke as the camera sees it, over its length."""
    stroke_vp = R.to_view_plane(R.camera_matrix(cam), stroke, orthographic=False)
    u, size = R.arc_length_parameter(stroke_vp), R.polyline_length(stroke_vp)
    out, moved = [], []
    for frame in range(FRAMES[0], FRAMES[1] + 1, 4):
        joints = R.to_view_plane(R.camera_matrix(cam), joints_ws(arm, bones, frame), orthographic=False)
        out.append(R.locate_on_polyline(stroke_vp, u, joints)[0].max() / size)
        moved.append(joints.mean(axis=0))
    return np.array(out), np.ptp(np.array(moved), axis=0).max() / size


def test_the_wolf_metarig_as_added_bakes_its_first_stroke_with_the_spine_on_it():
    new_scene()
    arm = R.add_metarig("wolf")
    bpy.ops.object.mode_set(mode='POSE')  # (every bone selected, as it comes)
    item, line = quick_start(arm)
    assert line == ("spine", "spine.011")
    bones = line_of(arm, *line)
    assert not U.all_keys(arm)
    cam, stroke = draw_and_bake(arm, item, bones[bones.index("spine.004"):])  # (the body's rest line, hips on)
    assert U.all_keys(arm)
    off, travelled = off_the_stroke(arm, cam, stroke, bones)
    assert off.max() < 2e-3, off
    assert travelled > 0.3, travelled  # (along the stroke: the body travels)


def test_the_generated_basic_human_bakes_its_first_stroke_with_the_def_spine_on_it():
    new_scene()
    rig = R.generate_rigify("armature_basic_human_metarig_add")
    set_state(rig, "object mode")
    item, line = quick_start(rig)
    assert line == ("spine_fk", "spine_fk.003")
    deform = ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
    cam, stroke = draw_and_bake(rig, item, deform)
    keyed = {R.bone_of(path) for path, _ in U.all_keys(rig)}
    assert keyed == {"torso", "spine_fk", "spine_fk.001", "spine_fk.002", "spine_fk.003"}, keyed
    off, travelled = off_the_stroke(rig, cam, stroke, deform)
    assert off.max() < 5e-3, off
    assert travelled > 0.3, travelled


def test_a_generated_rig_without_rigify_enabled_still_gives_its_torso_spine():
    new_scene()
    rig = R.generate_rigify("armature_basic_human_metarig_add")
    rigify = R.enable_rigify()
    bpy.ops.preferences.addon_disable(module=rigify)  # (the rig types are then read from the bones' stored values)
    try:
        assert not hasattr(rig.pose.bones["ORG-spine"], "rigify_type")
        set_state(rig, "object mode")
        item, line = quick_start(rig)
        assert line == ("spine_fk", "spine_fk.003")
    finally:
        R.enable_rigify()
