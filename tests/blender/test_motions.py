"""Motions stored in the .blend (issue 10, points 1 and 2): what a bake stores on the armature, several
motions per armature and several armatures, save and reload, disabling and enabling the extension,
newer or damaged data refused whole, re-baking bit for bit, and one motion copied to another
character (Rigify's shark's motion on the wolf's spine), after which the two evolve apart."""

import os

import addon_utils
import bpy
import numpy as np
import pytest

import blender_util as U
import rig_util as R

store = U.addon("store")
operations = U.addon("operations")
BakeError = U.addon("errors").BakeError


def arc(n=30, lift=3.0, width=7.0):
    y = np.linspace(-width, width, n)
    return np.column_stack([np.zeros(n), y, lift - 0.1 * y ** 2])


def two_rigs():
    """An arc stroke and a lower one, two armatures: Rig (a spine b0..b2 and a tail t0..t1 off b0) and
    Other (c0..c2), an orthographic camera."""
    scene = U.new_scene()
    U.add_camera(orthographic=True)
    U.add_stroke("Stroke", arc())
    U.add_stroke("Low", arc(lift=-1.0))
    rig = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)])
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    parent = rig.data.edit_bones["b0"]
    for k, (head, tail) in enumerate((((0, 0, 0), (0, -1, 0)), ((0, -1, 0), (0, -2, 0)))):
        bone = rig.data.edit_bones.new(f"t{k}")
        bone.head, bone.tail, bone.parent = head, tail, parent
        parent = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    other = U.add_chain("Other", [(0, 0, 1), (0, 1, 1), (0, 2, 1), (0, 3, 1)])
    for b in ("b0", "b1", "b2"):
        other.data.bones[b].name = "c" + b[1]
    return scene, rig, other


def stored(arm):
    return [(m.name, m.from_bone, m.to_bone) for m in arm.spacetime_sketch.motions]


def keys_of(arm):
    return U.all_keys(arm)


def assert_same_keys(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=str(key))


def test_a_bake_stores_its_motion_with_every_setting():
    scene, rig, _ = two_rigs()
    cam = bpy.data.objects["Camera"]
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", camera="Camera", frames=(3, 40),
           timing="arc", behavior="path", stretch=0.5, max_stretch=1.5, joints="even", bone_stretch="volume",
           inherit_stretch=True, keys="sparse", tolerance=0.004, key_span=7.0, allow_bones=("b1",))
    (item,) = rig.spacetime_sketch.motions
    assert rig.spacetime_sketch.version == U.addon("motion").DATA_VERSION
    assert (item.name, item.from_bone, item.to_bone, item.camera) == ("b0-b2", "b0", "b2", cam)
    assert (item.range_mode, item.frame_start, item.frame_end) == ("custom", 3, 40)
    assert (item.timing, item.behavior, item.joints, item.bone_stretch, item.keys) == \
        ("arc", "path", "even", "volume", "sparse")
    assert item.inherit_stretch and item.use_max_stretch
    np.testing.assert_allclose([item.stretch, item.max_stretch, item.tolerance, item.key_span],
                               [0.5, 1.5, 0.004, 7.0], rtol=1e-6)
    assert item.allow_bones == "b1"
    (base,) = item.layers
    assert (base.kind, base.stroke, base.gp_layer, base.frame, base.mute) == \
        ("base", bpy.data.objects["Stroke"], "Lines", 1, False)
    # Read back as plain data, the same motion.
    (m,) = store.read(rig)
    assert (m.frames, m.camera, m.settings.allow_bones, m.settings.max_stretch) == ((3, 40), "Camera", ("b1",),
                                                                                     pytest.approx(1.5))


def test_several_motions_per_armature_and_several_armatures():
    scene, rig, other = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
    U.bake(stroke="Low", armature="Rig", from_bone="t1", to_bone="t0", frames=(1, 30), motion="tail")
    U.bake(stroke="Low", armature="Other", from_bone="c0", to_bone="c2", frames=(1, 30))
    assert stored(rig) == [("b0-b2", "b0", "b2"), ("tail", "t1", "t0")]
    assert stored(other) == [("c0-c2", "c0", "c2")]
    listing = operations.listing()
    assert [(m["armature"], m["motion"]) for m in listing] == [("Other", "c0-c2"), ("Rig", "b0-b2"), ("Rig", "tail")] \
        or [(m["armature"], m["motion"]) for m in listing] == [("Rig", "b0-b2"), ("Rig", "tail"), ("Other", "c0-c2")]
    # Bake All bakes each, and gives the same keys as baking each on its own.
    before = keys_of(rig)
    summaries = operations.rebake_all(bpy.context, [rig])
    assert [s.motion for s in summaries] == ["b0-b2", "tail"]
    assert_same_keys(keys_of(rig), before)
    # A motion whose line shares a bone with another is refused by Bake All, and nothing is baked.
    U.bake(stroke="Low", armature="Rig", from_bone="t1", to_bone="b1", frames=(1, 30), motion="long")
    rig.animation_data_clear()
    with pytest.raises(BakeError, match="motions '(b0-b2|tail)' and 'long' of armature 'Rig' both drive bone"):
        operations.rebake_all(bpy.context, [rig])
    assert rig.animation_data is None


def test_save_reload_and_rebake_give_the_same_keys(tmp_path):
    scene, rig, _ = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30), keys="sparse")
    U.bake(stroke="Low", armature="Rig", from_bone="t1", to_bone="t0", frames=(1, 30), motion="tail")
    first = keys_of(rig)
    path = os.path.join(U.tmp_dir(), f"motions-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    rig = bpy.data.objects["Rig"]
    assert stored(rig) == [("b0-b2", "b0", "b2"), ("tail", "t1", "t0")]
    rig.animation_data_clear()
    operations.rebake_all(bpy.context, [rig])
    assert_same_keys(keys_of(rig), first)
    # From the command line too, on the saved file.
    r = U.run_command(path, "rebake", "--all")
    assert r.returncode == 0 and "baked 2 motions of 'Rig'" in r.stdout, r.stderr
    # One line per motion (what a farm's log shows).
    per_motion = [x for x in r.stdout.splitlines() if x.startswith("  baked motion")]
    assert len(per_motion) == 2 and "'b0-b2'" in per_motion[0] + per_motion[1] \
        and "'tail'" in per_motion[0] + per_motion[1], r.stdout
    bpy.ops.wm.open_mainfile(filepath=path)
    assert_same_keys(keys_of(bpy.data.objects["Rig"]), first)


def test_motions_survive_disabling_and_enabling_the_extension():
    scene, rig, _ = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30), timing="index")
    first = keys_of(rig)
    bpy.ops.preferences.addon_disable(module=U.EXTENSION)
    try:
        assert not hasattr(bpy.types.Object, "spacetime_sketch")
        assert not addon_utils.check(U.EXTENSION)[1]
    finally:
        bpy.ops.preferences.addon_enable(module=U.EXTENSION)
    ops = U.addon("operations")
    rig = bpy.data.objects["Rig"]
    assert stored(rig) == [("b0-b2", "b0", "b2")] and rig.spacetime_sketch.motions[0].timing == "index"
    rig.animation_data_clear()
    ops.rebake(bpy.context, rig, "b0-b2")
    assert_same_keys(keys_of(rig), first)


def test_a_newer_version_is_refused_whole():
    scene, rig, other = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
    U.bake(stroke="Low", armature="Other", from_bone="c0", to_bone="c2", frames=(1, 30))
    other.spacetime_sketch.version = 99
    before = {arm.name: keys_of(arm) for arm in (rig, other)}
    for call in (lambda: store.read(other), lambda: operations.rebake(bpy.context, other, "c0-c2"),
                 lambda: operations.rebake_all(bpy.context, [rig, other]), operations.listing):
        with pytest.raises(BakeError, match=r"armature 'Other' holds motions stored by a newer Space-Time Sketch "
                                            r"\(data version 99; this one reads up to 1\)") as info:
            call()
        assert "\n" not in str(info.value)
    # Bake All over both armatures refused before anything was baked: Rig's keys as they were.
    for arm in (rig, other):
        assert_same_keys(keys_of(arm), before[arm.name])


def damage_base_kind(item):
    item.layers[0].kind = 'oversketch'


def damage_second_base(item):
    layer = item.layers.add()
    layer.name, layer.kind, layer.stroke_name, layer.gp_layer = "Again", 'base', "Stroke", "Lines"


def damage_reference(item):
    layer = item.layers.add()
    layer.name, layer.kind, layer.stroke_name, layer.gp_layer = "Keys", 'oversketch', "Stroke", "Lines"
    key = layer.keys.add()
    key.frame, key.relative = 5, True
    for _ in range(3):
        key.reference.add()


def damage_no_layers(item):
    item.layers.clear()


def damage_body_line(item):
    item.to_bone = ""


@pytest.mark.parametrize("damage, words", [
    (damage_base_kind, "its base is not its first layer"),
    (damage_second_base, "its layer 'Again' is a second base"),
    (damage_reference, "has a reference of 3 points"),
    (damage_no_layers, "it has no layers"),
    (damage_body_line, "no From or To bone"),
])
def test_damaged_data_is_refused_with_one_line(damage, words):
    scene, rig, _ = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
    before = keys_of(rig)
    damage(rig.spacetime_sketch.motions[0])
    with pytest.raises(BakeError, match="motion 'b0-b2' is damaged: .*" + words) as info:
        operations.rebake(bpy.context, rig, "b0-b2")
    assert "\n" not in str(info.value)
    assert_same_keys(keys_of(rig), before)


def test_a_motion_that_fails_to_bake_is_not_stored():
    scene, rig, _ = two_rigs()
    U.add_stroke("Short", np.column_stack([np.zeros(5), np.linspace(0, 1, 5), np.zeros(5)]))
    with pytest.raises(BakeError, match="shorter than the body"):
        U.bake(stroke="Short", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
    assert stored(rig) == [] and rig.animation_data is None
    # And a stored motion whose edit fails to bake keeps its old settings.
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 30))
    with pytest.raises(BakeError, match="no cusp"):
        operations.set_settings(bpy.context, rig, "b0-b2", behavior="bounce")
    assert rig.spacetime_sketch.motions[0].behavior == "auto"


def test_renamed_and_deleted_strokes_and_cameras():
    scene, rig, _ = two_rigs()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", camera="Camera", frames=(1, 30))
    first = keys_of(rig)
    # Renamed objects are followed (the motion refers to them, not to their names) ...
    bpy.data.objects["Stroke"].name = "Path"
    bpy.data.objects["Camera"].name = "Cam"
    operations.rebake(bpy.context, rig, "b0-b2")
    assert_same_keys(keys_of(rig), first)
    (m,) = store.read(rig)
    assert (m.base.stroke, m.camera) == ("Path", "Cam")
    # ... a renamed layer is not (Grease Pencil layers are referred to by name) ...
    bpy.data.objects["Path"].data.layers["Lines"].name = "Renamed"
    with pytest.raises(BakeError, match="layer 'Base' of motion 'b0-b2' refers to the Grease Pencil layer 'Lines' of "
                                        "'Path', which is gone .*its layers: 'Renamed'"):
        operations.rebake(bpy.context, rig, "b0-b2")
    bpy.data.objects["Path"].data.layers["Renamed"].name = "Lines"
    # ... and deleted objects are named.
    bpy.data.objects.remove(bpy.data.objects["Path"])
    with pytest.raises(BakeError, match="the Grease Pencil object 'Path' of layer 'Base' of motion 'b0-b2' was "
                                        "deleted"):
        operations.rebake(bpy.context, rig, "b0-b2")
    bpy.data.objects.remove(bpy.data.objects["Cam"])
    with pytest.raises(BakeError, match="the camera of motion 'b0-b2' 'Cam' was deleted"):
        operations.rebake(bpy.context, rig, "b0-b2")
    assert_same_keys(keys_of(rig), first)


def test_a_camera_field_emptied_by_the_user_is_the_scenes_camera_not_a_deleted_one():
    scene, rig, _ = two_rigs()
    scene_camera = scene.camera
    U.add_camera("Side", location=(25.0, 3.0, 2.0))  # perspective, off to one side: another view
    scene.camera = scene_camera
    bpy.context.view_layer.update()  # (its world matrix)
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", camera="Side", frames=(1, 30))
    through_side = keys_of(rig)
    rig.spacetime_sketch.motions["b0-b2"].camera = None  # as the panel's field's X does
    operations.rebake(bpy.context, rig, "b0-b2")
    (m,) = store.read(rig)
    assert m.camera is None
    through_scene = keys_of(rig)  # baked through the scene's camera now: another view, other keys
    assert any(not np.array_equal(through_scene[k], through_side[k]) for k in through_side)
    operations.rebake(bpy.context, rig, "b0-b2")
    assert_same_keys(keys_of(rig), through_scene)


# --- One motion, any character: the shark's motion on the wolf's spine ---------------------------------

def shark_and_wolf():
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = 1, 48
    shark = R.add_metarig("shark")
    wolf = R.add_metarig("wolf", location=(0.0, 0.0, 0.0), scale=(0.5, 0.5, 0.5))
    spec = R.METARIG_LINES["shark"]
    chain, a = R.line_bones(shark.data.bones, spec["root"], spec["tip"])
    line_ws = R.rest_line_ws(shark, R.gapless_rest_joints_as(shark.data.bones, chain, a))
    cam = R.add_fitted_camera(line_ws, R.view_direction(line_ws, (0, 0, 1), tilt=0.0), True, frames=(1, 48))
    shape, delta_time = R.stroke_shape("arc_steady")
    points = R.fitted_stroke_ws(cam, line_ws, shape, width_factor=4.0).astype(np.float32)
    U.add_stroke("Swim", points, delta_time)
    return scene, shark, wolf, cam


def distance_to_polyline(points, p):
    a, d = points[:-1], np.diff(points, axis=0)
    x = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + x[:, None] * d - p, axis=1)))


def lines_in_view(cam, arm, scene, joint_bones, frames):
    """Blender's evaluation of the body line's joints at each frame, in the camera's view plane (F, J, 2)."""
    evaluation = R.evaluate_frames(scene, arm, cam, frames)
    joints_as = R.joints_from(evaluation, joint_bones)
    out = []
    for k, joints in enumerate(joints_as):
        m = evaluation["world_from_armature"][k]
        out.append(R.to_view_plane(evaluation["world_from_camera"][k], joints @ m[:3, :3].T + m[:3, 3], True))
    return np.array(out)


def test_the_sharks_motion_copied_to_the_wolfs_spine():
    scene, shark, wolf, cam = shark_and_wolf()
    shark_spec, wolf_spec = R.METARIG_LINES["shark"], R.METARIG_LINES["wolf-spine"]
    U.bake(stroke="Swim", armature=shark.name, from_bone=shark_spec["root"], to_bone=shark_spec["tip"],
           motion="swim", timing="arc", behavior="path")
    shark_keys = keys_of(shark)
    summary = operations.copy_motion(bpy.context, shark, "swim", wolf, wolf_spec["root"], wolf_spec["tip"],
                                     new_name="swim")
    # The copy: the same layers and settings, on its own copy of the strokes.
    (copy,) = store.read(wolf)
    (original,) = store.read(shark)
    assert (copy.from_bone, copy.to_bone) == (wolf_spec["root"], wolf_spec["tip"])
    assert copy.settings == original.settings and len(copy.layers) == len(original.layers)
    assert copy.base.stroke != original.base.stroke and copy.base.gp_layer == original.base.gp_layer
    copied_gp = bpy.data.objects[copy.base.stroke]
    assert copied_gp.data != bpy.data.objects["Swim"].data
    # Baked there: Blender's evaluation of the wolf's spine lies on the line it follows, at every frame.
    chain = R.line_bones(wolf.data.bones, wolf_spec["root"], wolf_spec["tip"])[0]
    assert summary.chain == chain
    line = summary.line_vp
    length = R.polyline_length(line)
    frames = list(range(1, 49, 6))
    seen = lines_in_view(cam, wolf, scene, summary.joint_bones, frames)
    for k, frame in enumerate(frames):
        targets = summary.targets_vp[frame - 1]
        assert np.abs(seen[k] - targets).max() < 1e-3 * length, frame
        for p in targets:
            assert distance_to_polyline(line, p) < 1e-6 * length
    # The shark's keys are untouched by the copy.
    assert_same_keys(keys_of(shark), shark_keys)
    # The two evolve apart: the copy's stroke redrawn and its settings changed, re-baked: the shark
    # keeps its keys, and baking the shark again gives them again.
    drawing = copied_gp.data.layers[copy.base.gp_layer].frames[0].drawing
    points = np.empty(3 * len(drawing.attributes["position"].data), np.float32)
    drawing.attributes["position"].data.foreach_get("vector", points)
    drawing.attributes["position"].data.foreach_set("vector", (points.reshape(-1, 3) * 1.1).ravel())
    wolf_before = keys_of(wolf)
    operations.set_settings(bpy.context, wolf, "swim", timing="index")
    wolf_after = keys_of(wolf)
    assert any(not np.array_equal(wolf_after[k], wolf_before[k]) for k in wolf_before)
    assert store.read(shark)[0].settings.timing == "arc"
    assert_same_keys(keys_of(shark), shark_keys)
    operations.rebake(bpy.context, shark, "swim")
    assert_same_keys(keys_of(shark), shark_keys)


def test_the_sharks_motion_copied_with_its_layers_keeps_them_on_the_wolf():
    scene, shark, wolf, cam = shark_and_wolf()
    shark_spec, wolf_spec = R.METARIG_LINES["shark"], R.METARIG_LINES["wolf-spine"]
    U.bake(stroke="Swim", armature=shark.name, from_bone=shark_spec["root"], to_bone=shark_spec["tip"],
           motion="swim", timing="arc", behavior="path")
    # A wave on its own Grease Pencil layer of the stroke's object (the shape matters, not where it
    # is), drawn facing the camera (which looks down -Z), longer than the body.
    swim = bpy.data.objects["Swim"]
    x = np.linspace(0.0, 12.0, 241)
    wave = np.column_stack([x, 0.6 * np.sin(2 * np.pi * 2 * x / 12.0), np.zeros_like(x)]).astype(np.float32)
    wave_layer = swim.data.layers.new("Wave")
    drawing = wave_layer.frames.new(1).drawing
    drawing.add_strokes([len(wave)])
    drawing.attributes["position"].data.foreach_set("vector", wave.ravel())
    operations.add_wave(bpy.context, shark, "swim", "Swim", "Wave", 1, cycles=1.0)
    operations.add_twist(bpy.context, shark, "swim", [(0.5, 24, 40.0)])
    shark_keys = keys_of(shark)
    operations.copy_motion(bpy.context, shark, "swim", wolf, wolf_spec["root"], wolf_spec["tip"], new_name="swim")
    (copy,) = store.read(wolf)
    (original,) = store.read(shark)
    assert [(x.name, x.kind) for x in copy.layers] == [(x.name, x.kind) for x in original.layers]
    assert [x.kind for x in copy.layers[1:]] == ["wave", "twist"]
    # The wave reads the copied object's Wave layer, the twist keeps its cans.
    assert copy.layers[1].stroke == copy.base.stroke != "Swim" and copy.layers[1].gp_layer == "Wave"
    assert copy.layers[2].cans == original.layers[2].cans
    # Both apply on the wolf: muting either changes its keys; the shark keeps its own.
    baked = keys_of(wolf)
    for layer in ("Wave", "Twist"):
        name = next(x.name for x in copy.layers if x.name.startswith(layer))
        operations.edit_layer(bpy.context, wolf, "swim", name, mute=True)
        assert any(not np.array_equal(keys_of(wolf)[k], baked[k]) for k in baked), layer
        operations.edit_layer(bpy.context, wolf, "swim", name, mute=False)
        assert_same_keys(keys_of(wolf), baked)
    assert_same_keys(keys_of(shark), shark_keys)


def test_copy_motion_on_the_command_line(tmp_path):
    scene, shark, wolf, cam = shark_and_wolf()
    shark, wolf = shark.name, wolf.name
    spec, wolf_spec = R.METARIG_LINES["shark"], R.METARIG_LINES["wolf-spine"]
    path = os.path.join(U.tmp_dir(), f"copy-{os.getpid()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    r = U.run_command(path, "bake", "--stroke", "Swim", "--armature", shark, "--chain",
                      f"{spec['root']}:{spec['tip']}", "--motion", "swim", "--timing", "arc", "--scene-range")
    assert r.returncode == 0, r.stderr
    r = U.run_command(path, "copy-motion", "--armature", shark, "--motion", "swim", "--to-armature", wolf,
                      "--chain", f"{wolf_spec['root']}:{wolf_spec['tip']}", "--name", "swim", "--share-strokes")
    assert r.returncode == 0 and f"baked motion 'swim': 12 bones" in r.stdout, r.stderr
    bpy.ops.wm.open_mainfile(filepath=path)
    (copy,) = store.read(bpy.data.objects[wolf])
    assert copy.base.stroke == "Swim"  # shared, as asked
    # A copy under a name the wolf already has is refused, with nothing written.
    before = U.digest(path)
    r = U.run_command(path, "copy-motion", "--armature", shark, "--motion", "swim", "--to-armature", wolf,
                      "--chain", f"{wolf_spec['root']}:{wolf_spec['tip']}", "--name", "swim")
    assert r.returncode == 1 and "already has a motion named 'swim'" in r.stderr and U.digest(path) == before
    assert [line for line in r.stderr.splitlines() if line.startswith("spacetime_sketch:")] == \
        [line for line in r.stderr.splitlines() if "error" in line]
