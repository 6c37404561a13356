"""Where a bake's keys go: the NLA strip being tweaked (at the strip's own time), the active action,
a new action named after the stroke, the right slot (4.4+); F-curves grouped per bone.

Each bake is checked by Blender's own evaluation: the posed chain at each scene frame must be the
one a plain bake (no NLA, a fresh action) gives at that frame."""

import bpy
import numpy as np
import pytest

import blender_util as U

SLOTTED = bpy.app.version >= (4, 4, 0)
CHAIN = ["b0", "b1", "b2"]
TOL = 1e-5 * 3.5  # of the rig's size


def scene(frame_end=120):
    """An arc stroke seen by an orthographic camera, a chain b0..b2 and one more bone b3 below it."""
    s = U.new_scene()
    s.frame_end = frame_end
    U.add_camera(orthographic=True)
    n = 30
    y = np.linspace(-7, 7, n)
    U.add_stroke("Stroke", np.column_stack([np.zeros(n), y, 3 - 0.1 * y ** 2]))
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 3.5, 0)])
    return s, arm


def bake(frames, **options):
    return U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b2", frames=frames, **options)


def posed(s, arm, frames):
    """Blender's evaluation: the chain's pose matrices (armature space) at each scene frame."""
    out = []
    for f in range(frames[0], frames[1] + 1):
        s.frame_set(f)
        out.append([np.array(arm.pose.bones[n].matrix) for n in CHAIN])
    return np.array(out)


_REFERENCE = {}


def reference(frames):
    """The chain's evaluated pose after a plain bake (no NLA, a new action) over `frames`."""
    if frames not in _REFERENCE:
        s, arm = scene()
        bake(frames)
        _REFERENCE[frames] = posed(s, arm, frames)
    return _REFERENCE[frames]


def fcurves(action, slot=None):
    """The F-curves of an action (its slot's, 4.4+), read without creating anything."""
    if not SLOTTED:
        return list(action.fcurves)
    from bpy_extras import anim_utils
    bag = anim_utils.action_get_channelbag_for_slot(action, slot)
    return list(bag.fcurves) if bag is not None else []


def keys(action, slot=None):
    """{(data_path, index): (frame, value) array} of an action (slot)."""
    out = {}
    for fc in fcurves(action, slot):
        co = np.empty(2 * len(fc.keyframe_points), np.float32)
        fc.keyframe_points.foreach_get("co", co)
        out[(fc.data_path, fc.array_index)] = co.reshape(-1, 2)
    return out


def keyed_action(arm, name, bone, frames, prop="location"):
    """An action with keys on one bone's property at the given frames (the values vary), made the
    armature's active action."""
    pb = arm.pose.bones[bone]
    for k, f in enumerate(frames):
        setattr(pb, prop, (0.01 * (k + 1),) * 3)
        pb.keyframe_insert(prop, frame=f)
    action = arm.animation_data.action
    action.name = name
    return action


def push_to_nla(arm, action, start):
    anim = arm.animation_data
    track = anim.nla_tracks.new()
    strip = track.strips.new(action.name, start, action)
    anim.action = None
    return track, strip


def walk_in_tweak_mode(arm, start=20, scale=1.0, repeat=1.0, reverse=False):
    """Below, a strip of an action 'Other' keying b0; above, the strip 'Walk' (action frames 1..30,
    keys on b3, and on b1's scale at 1, 15 and 30) placed as asked and being tweaked."""
    other = keyed_action(arm, "Other", "b0", (1, 120))
    push_to_nla(arm, other, 1)
    keyed_action(arm, "Walk", "b3", (1, 30))
    walk = keyed_action(arm, "Walk", "b1", (1, 15, 30), prop="scale")
    track, strip = push_to_nla(arm, walk, start)
    strip.use_reverse = reverse
    strip.scale = scale
    strip.repeat = repeat
    anim = arm.animation_data
    anim.nla_tracks.active = track
    strip.select = True
    anim.use_tweak_mode = True
    assert anim.use_tweak_mode and anim.action == walk
    return other, walk, strip


@pytest.mark.parametrize("placement, frames", [
    (dict(start=20, scale=2.0), (25, 70)),                  # offset, slowed down: half-frame action keys
    (dict(start=10, repeat=3.0), (40, 66)),                 # inside the second of three repeats
    (dict(start=5, scale=1.5, reverse=True), (10, 45)),     # played backwards
])
def test_tweak_mode_keys_the_tweaked_strip_at_its_own_time(placement, frames):
    expected = reference(frames)
    s, arm = scene()
    other, walk, strip = walk_in_tweak_mode(arm, **placement)
    anim = arm.animation_data
    slot = anim.action_slot if SLOTTED else None
    other_slot = arm.animation_data.nla_tracks[0].strips[0].action_slot if SLOTTED else None
    other_before = keys(other, other_slot)
    actions_before = set(bpy.data.actions)
    bake(frames)
    assert set(bpy.data.actions) == actions_before and anim.action == walk  # no new action
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)

    written = keys(walk, slot)
    scale, first = placement.get("scale", 1.0), placement["start"]
    scene_frames = np.arange(frames[0], frames[1] + 1.0)
    if placement.get("reverse"):
        action_frames = 30.0 - (scene_frames - first) / scale
    else:
        action_frames = 1.0 + np.mod(scene_frames - first, 29.0 * scale) / scale
    np.testing.assert_allclose(written[('pose.bones["b1"].rotation_quaternion', 0)][:, 0], np.sort(action_frames),
                               atol=1e-4)
    # b1's own scale keys at action frames 1 and 30 are outside the baked action frames: kept; the
    # one at 15 is inside: replaced.
    scale_frames = written[('pose.bones["b1"].scale', 0)][:, 0]
    assert scale_frames[0] == 1.0 and scale_frames[-1] == 30.0 and len(scale_frames) == len(scene_frames) + 2
    assert written[('pose.bones["b3"].location', 0)][:, 0].tolist() == [1.0, 30.0]
    after = keys(other, other_slot)
    assert after.keys() == other_before.keys()
    for key in after:
        np.testing.assert_array_equal(after[key], other_before[key])

    # Out of tweak mode the strip plays the same keys at the same scene frames.
    anim.use_tweak_mode = False
    assert anim.action is None
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)


@pytest.mark.parametrize("placement, frames", [
    (dict(start=5, scale=1.5, reverse=True), (10, 48)),  # the last key's handle lies beyond the strip's end
    (dict(start=20, scale=2.0), (20, 70)),               # the first key's handle lies before its start
])
def test_tweak_mode_sparse_keys_play_as_a_plain_sparse_bake(placement, frames):
    # Sparse Bezier keys written at the strip's time (a reversed strip swaps each key's handles) play
    # at the scene frames as the same keys baked without NLA: the time map is affine, and a Bezier
    # curve mapped by it is the same curve.
    s, arm = scene()
    plain = bake(frames, keys="sparse")
    assert 2 < plain.key_frames < frames[1] - frames[0] + 1
    expected = posed(s, arm, frames)
    s, arm = scene()
    walk_in_tweak_mode(arm, **placement)
    tweaked = bake(frames, keys="sparse")
    assert tweaked.key_frames == plain.key_frames
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=20 * TOL)


def test_tweak_mode_finds_the_tweaked_one_of_two_strips_of_one_action():
    frames = (45, 90)
    expected = reference(frames)
    s, arm = scene()
    keyed_action(arm, "Walk", "b3", (1, 30))
    walk = keyed_action(arm, "Walk", "b1", (1, 15, 30), prop="scale")
    push_to_nla(arm, walk, 1)
    track, strip = push_to_nla(arm, walk, 40)
    strip.scale = 2.0
    anim = arm.animation_data
    anim.nla_tracks.active = track
    strip.select = True
    anim.use_tweak_mode = True
    bake(frames)
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)
    written = keys(walk, anim.action_slot if SLOTTED else None)[('pose.bones["b0"].location', 0)][:, 0]
    np.testing.assert_allclose(written, 1.0 + (np.arange(45.0, 91.0) - 40.0) / 2.0, atol=1e-4)


@pytest.mark.parametrize("placement, frames, message", [
    (dict(start=20, scale=2.0), (10, 40), "not all inside the strip"),
    (dict(start=20, scale=2.0), (60, 90), "not all inside the strip"),
    (dict(start=10, repeat=3.0), (30, 45), "more than one repeat"),
])
def test_tweak_mode_frames_the_strip_cannot_show_are_refused(placement, frames, message):
    s, arm = scene()
    other, walk, strip = walk_in_tweak_mode(arm, **placement)
    slot = arm.animation_data.action_slot if SLOTTED else None
    before = keys(walk, slot)
    inherit = [b.inherit_scale for b in arm.data.bones]
    with pytest.raises(U.addon("errors").BakeError, match=message) as info:
        bake(frames)
    assert "\n" not in str(info.value) and repr(strip.name) in str(info.value)
    assert keys(walk, slot).keys() == before.keys() and [b.inherit_scale for b in arm.data.bones] == inherit


def test_tweak_mode_refuses_an_animated_strip_time():
    s, arm = scene()
    other, walk, strip = walk_in_tweak_mode(arm, start=20)
    strip.use_animated_time = True
    with pytest.raises(U.addon("errors").BakeError, match="animated strip time"):
        bake((25, 40))


def test_active_action_over_nla_strips_is_keyed_at_scene_frames():
    frames = (25, 70)
    expected = reference(frames)
    s, arm = scene()
    walk = keyed_action(arm, "Walk", "b1", (1, 30), prop="scale")
    track, strip = push_to_nla(arm, walk, 20)
    strip.scale = 2.0
    active = keyed_action(arm, "Active", "b3", (1, 120))
    walk_before = keys(walk, strip.action_slot if SLOTTED else None)
    bake(frames)
    anim = arm.animation_data
    assert anim.action == active and not anim.use_tweak_mode
    written = keys(active, anim.action_slot if SLOTTED else None)
    np.testing.assert_array_equal(written[('pose.bones["b0"].location', 1)][:, 0], np.arange(25.0, 71.0))
    assert written[('pose.bones["b3"].location', 0)][:, 0].tolist() == [1.0, 120.0]
    walk_after = keys(walk, strip.action_slot if SLOTTED else None)
    assert walk_after.keys() == walk_before.keys()
    for key in walk_after:
        np.testing.assert_array_equal(walk_after[key], walk_before[key])
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)


def test_no_action_makes_one_named_after_the_stroke():
    s, arm = scene()
    assert arm.animation_data is None
    bake((1, 30))
    anim = arm.animation_data
    assert anim.action is not None and anim.action.name == "StrokeAction"
    if SLOTTED:
        assert anim.action_slot is not None and anim.action_slot.identifier == "OBRig"
        assert [slot.identifier for slot in anim.action.slots] == ["OBRig"]
    assert len(keys(anim.action, anim.action_slot if SLOTTED else None)[('pose.bones["b1"].scale', 2)]) == 30


def test_fcurves_are_grouped_per_bone():
    s, arm = scene()
    action = keyed_action(arm, "Mine", "b3", (1, 30))
    anim = arm.animation_data
    slot = anim.action_slot if SLOTTED else None
    if SLOTTED:  # an ungrouped F-curve of a chain channel and one in a group of the user's
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(action, slot)
        loose = bag.fcurves.new('pose.bones["b1"].scale', index=0)
        mine = bag.fcurves.new('pose.bones["b2"].scale', index=1)
        mine.group = bag.groups.new("Mine")
    else:
        loose = action.fcurves.new('pose.bones["b1"].scale', index=0)
        mine = action.fcurves.new('pose.bones["b2"].scale', index=1, action_group="Mine")
    assert loose.group is None
    bake((1, 30))
    groups = {}
    for fc in fcurves(action, slot):
        bone = fc.data_path.split('"')[1]
        if bone == "b3":  # the user's keys, grouped as Blender's keying did
            continue
        if fc.data_path == 'pose.bones["b2"].scale' and fc.array_index == 1:
            assert fc.group.name == "Mine"
            continue
        assert fc.group is not None and fc.group.name == bone, (fc.data_path, fc.array_index)
        groups.setdefault(bone, []).append(fc)
    # b0 moves (location, rotation, scale), b1 and b2 turn and stretch: 10 and 7 channels.
    assert {bone: len(f) for bone, f in groups.items()} == {"b0": 10, "b1": 7, "b2": 6}


@pytest.mark.skipif(not SLOTTED, reason="slotted actions are Blender 4.4+")
def test_the_assigned_slot_is_keyed_and_no_other():
    frames = (1, 30)
    expected = reference(frames)
    s, arm = scene()
    other = bpy.data.objects.new("Other", None)
    s.collection.objects.link(other)
    other.keyframe_insert("location", frame=1)
    other.location = (1, 2, 3)
    other.keyframe_insert("location", frame=10)
    action = other.animation_data.action
    other_slot = other.animation_data.action_slot
    custom = action.slots.new(id_type='OBJECT', name="Custom")
    anim = arm.animation_data_create()
    anim.action = action
    anim.action_slot = custom
    other_before = keys(action, other_slot)
    bake(frames)
    assert anim.action == action and anim.action_slot == custom and len(action.slots) == 2
    assert ('pose.bones["b1"].rotation_quaternion', 0) in keys(action, custom)
    after = keys(action, other_slot)
    assert after.keys() == other_before.keys()
    for key in after:
        np.testing.assert_array_equal(after[key], other_before[key])
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)
    s.frame_set(10)
    assert tuple(other.location) == (1.0, 2.0, 3.0)


@pytest.mark.skipif(not SLOTTED, reason="slotted actions are Blender 4.4+")
def test_an_action_with_slots_for_other_data_only_gets_a_new_slot():
    frames = (1, 30)
    expected = reference(frames)
    s, arm = scene()
    other = bpy.data.objects.new("Other", None)
    s.collection.objects.link(other)
    other.keyframe_insert("location", frame=1)
    action = other.animation_data.action
    other_slot = other.animation_data.action_slot
    camera_slot = action.slots.new(id_type='CAMERA', name="Rig")  # same name, other kind of data
    anim = arm.animation_data_create()
    anim.action = action
    assert anim.action_slot is None  # Blender found no slot for the armature
    other_before = keys(action, other_slot)
    bake(frames)
    slot = anim.action_slot
    assert slot is not None and slot not in (other_slot, camera_slot) and slot.identifier == "OBRig"
    assert slot.target_id_type in {'OBJECT', 'UNSPECIFIED'}
    assert ('pose.bones["b1"].rotation_quaternion', 0) in keys(action, slot)
    assert keys(action, camera_slot) == {}
    after = keys(action, other_slot)
    assert after.keys() == other_before.keys()
    np.testing.assert_allclose(posed(s, arm, frames), expected, atol=TOL)


def animation_state():
    """Everything a bake may create or change in the file's animation, as plain values: every
    action with its slots, layers, strips, channelbags, groups and F-curves (with their keys), and
    each object's assigned action and slot."""
    def keys(fc):
        co = np.empty(2 * len(fc.keyframe_points), np.float32)
        fc.keyframe_points.foreach_get("co", co)
        return (fc.data_path, fc.array_index, fc.group.name if fc.group else None, co.tobytes())

    def bag_state(bag):
        return ([g.name for g in bag.groups], [keys(fc) for fc in bag.fcurves])
    actions = {}
    for action in bpy.data.actions:
        if SLOTTED:
            actions[action.name] = ([s.identifier for s in action.slots],
                                    [[[(bag.slot.identifier, bag_state(bag)) for bag in strip.channelbags]
                                      for strip in layer.strips] for layer in action.layers])
        else:
            actions[action.name] = bag_state(action)
    objects = {}
    for obj in bpy.data.objects:
        anim = obj.animation_data
        objects[obj.name] = None if anim is None else (
            anim.action.name if anim.action else None, anim.action_slot.identifier if SLOTTED and anim.action_slot else None)
    bones = {b.name: (b.rotation_mode, b.bone.inherit_scale) for b in bpy.data.objects["Rig"].pose.bones}
    return actions, objects, bones


def no_animation(arm):
    pass


def keys_on_another_bone(arm):
    """An action with keys on b3 (outside the line) and on b0's location (inside it)."""
    arm.pose.bones["b3"].rotation_mode = 'XYZ'
    arm.keyframe_insert('pose.bones["b3"].rotation_euler', frame=4)
    arm.keyframe_insert('pose.bones["b0"].location', frame=200)


def empty_channels(arm):
    """The line's own F-curves already there, without keys (the bake would add its keys to them)."""
    keys_on_another_bone(arm)
    for index in range(4):
        fc = arm.keyframe_insert('pose.bones["b1"].rotation_quaternion', index=index, frame=1)
    action = arm.animation_data.action
    for fc in fcurves(action, arm.animation_data.action_slot if SLOTTED else None):
        if fc.data_path.endswith('["b1"].rotation_quaternion'):
            fc.keyframe_points.clear()


def action_without_a_slot(arm):
    """4.4+: an assigned action with no slot for the armature yet (the bake makes one)."""
    arm.animation_data_create()
    arm.animation_data.action = bpy.data.actions.new("Handmade")


@pytest.mark.parametrize("keys", ["every-frame", "sparse"])
@pytest.mark.parametrize("setup", [no_animation, keys_on_another_bone, empty_channels, action_without_a_slot])
def test_a_solve_that_fails_after_the_keys_were_made_takes_them_back(setup, keys):
    """The core checks its input before anything is written; the F-curves and keys are then made
    while it solves. Should the solve still fail (forced here), all of that is taken back: the
    file's animation is as it was, and the error is one line."""
    import spacetime_sketch_native as native
    s, arm = scene()
    for bone in arm.pose.bones:
        bone.rotation_mode = 'XYZ'
    setup(arm)
    before = animation_state()
    native._fail_next_solve("the solve failed on purpose")
    with pytest.raises(U.addon("errors").BakeError, match="^the solve failed on purpose$"):
        bake((1, 120), keys=keys)
    assert animation_state() == before
    # The next bake is not disturbed, and plays as a plain one.
    bake((1, 120), keys=keys)
    if keys == "every-frame" and setup is no_animation:
        np.testing.assert_allclose(posed(s, arm, (1, 120)), reference((1, 120)), atol=TOL)


@pytest.mark.parametrize("setup", [no_animation, keys_on_another_bone, action_without_a_slot])
@pytest.mark.parametrize("stroke, options, message", [
    ("Stroke", {"behavior": "bounce"}, "the stroke has no cusp"),
    ("Short", {}, "shorter than the body"),
], ids=["no-cusp-to-bounce-on", "stroke-shorter-than-the-body"])
def test_input_the_core_refuses_leaves_the_animation_as_it_was(setup, stroke, options, message):
    """The core checks its part of the input on its own thread while the F-curves are made: what
    it refuses is taken back like a failed solve."""
    s, arm = scene()
    U.add_stroke("Short", np.column_stack([np.zeros(5), np.linspace(0, 1, 5), np.zeros(5)]))
    setup(arm)
    before = animation_state()
    with pytest.raises(U.addon("errors").BakeError, match=message):
        U.bake(stroke=stroke, armature="Rig", from_bone="b0", to_bone="b2", frames=(1, 120), **options)
    assert animation_state() == before
