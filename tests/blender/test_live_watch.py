"""Live motions after edits no Live macro wraps (issue 14, point 1), headless in both Blenders: the
strokes changed through Blender's data (as the X menu's delete, smoothing, the Tweak tool or the
Dope Sheet change them), the depsgraph's update noted by the add-on's handler, then its check
(watch.catch_up, which the GUI's timer runs once no edit is running): the live motion is baked again
from the strokes as they are now; nothing is baked when nothing the motion reads changed (a
selection, a frame change, its own re-bake), nor for a motion not live; a stroke it cannot use
keeps the last good keys, bit for bit, and is not tried again until the strokes change."""

import bpy
import numpy as np
import pytest

import blender_util as U
from sketch_util import distance_to_polyline

FRAMES = (1, 61)
CHAIN = ["b0", "b1", "b2", "b3"]


def arc(n=41, lift=0.0):
    y = np.linspace(-6.0, 6.0, n)
    return np.column_stack([np.zeros(n), y, 2.0 + lift - 0.04 * y ** 2])


def stroke_and_rig():
    """A new scene: a timed arc (Grease Pencil object Stroke) and a 4-bone chain (Rig)."""
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    U.add_camera(orthographic=True)
    gp = U.add_stroke("Stroke", arc(), delta_time=np.linspace(0.0, 2.0, 41))
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 0.4, 0), (0, 0.8, 0), (0, 1.2, 0), (0, 1.6, 0)])
    return scene, gp, arm


@pytest.fixture
def live_scene():
    scene, gp, arm = stroke_and_rig()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=FRAMES, behavior="path")
    arm.spacetime_sketch.motions[0].live = True
    watch = U.addon("watch")
    bpy.context.view_layer.update()
    watch.catch_up(print)  # (whatever the set-up left noted)
    return scene, gp, arm, watch


def drawing(gp):
    return gp.data.layers["Lines"].frames[0].drawing


def set_points(gp, points_ws):
    drawing(gp).attributes["position"].data.foreach_set("vector", np.asarray(points_ws, np.float32).ravel())


def off(scene, arm, points):
    """How far the body is from the stroke's points at a few frames, at most (Blender's evaluation)."""
    return max(distance_to_polyline(U.evaluated_joints_ws(scene, arm, CHAIN, f)[:, 1:], points[:, 1:]).max()
               for f in (1, 20, 40, 61))


class Warnings(list):
    def __call__(self, kind, message):
        self.append((kind, message))


def test_every_bake_stamps_the_motion_with_its_strokes(live_scene):
    _, _, arm, watch = live_scene
    item = arm.spacetime_sketch.motions[0]
    assert len(item.live_strokes) == 32 and item.live_strokes == watch.fingerprint(item)


def test_points_edited_through_the_data_bake_the_live_motion_again(live_scene):
    scene, gp, arm, watch = live_scene
    assert off(scene, arm, arc()) < 0.1
    set_points(gp, arc(lift=1.0))  # (as a G, a smoothing or the Tweak tool would leave them)
    bpy.context.view_layer.update()
    assert "Stroke" in watch._dirty  # (the depsgraph handler saw the Grease Pencil data change)
    assert watch.catch_up(print) == [("Rig", arm.spacetime_sketch.motions[0].name)]
    assert off(scene, arm, arc(lift=1.0)) < 0.1 and off(scene, arm, arc()) > 0.5
    keys = U.all_keys(arm)
    assert watch.catch_up(print) == []  # (checked again: nothing changed since)
    assert U.all_keys(arm).keys() == keys.keys()
    for path, value in keys.items():
        np.testing.assert_array_equal(U.all_keys(arm)[path], value)


def test_the_grease_pencil_object_moved_bakes_it_again(live_scene):
    scene, gp, arm, watch = live_scene
    gp.location.z += 1.0
    bpy.context.view_layer.update()
    assert len(watch.catch_up(print)) == 1
    assert off(scene, arm, arc(lift=1.0)) < 0.1


def test_a_selection_or_frame_changes_bake_nothing(live_scene):
    scene, gp, arm, watch = live_scene
    keys = U.all_keys(arm)
    sel = drawing(gp).attributes.get(".selection") or drawing(gp).attributes.new(".selection", 'BOOLEAN', 'POINT')
    sel.data.foreach_set("value", np.arange(len(sel.data)) % 2 == 0)
    bpy.context.view_layer.update()
    assert watch.catch_up(print) == []
    for frame in range(FRAMES[0], FRAMES[1] + 1):  # (an idle scene: playback costs nothing)
        scene.frame_set(frame)
    assert not watch._dirty, watch._dirty
    assert watch.catch_up(print) == []
    after = U.all_keys(arm)
    for path, value in keys.items():
        np.testing.assert_array_equal(after[path], value)


def test_a_motion_not_live_is_left_alone(live_scene):
    scene, gp, arm, watch = live_scene
    arm.spacetime_sketch.motions[0].live = False
    set_points(gp, arc(lift=1.0))
    bpy.context.view_layer.update()
    assert watch.catch_up(print) == []
    assert off(scene, arm, arc()) < 0.1


def test_an_unstamped_motion_is_stamped_not_baked(live_scene):
    """(a file from before stamps, opened: nothing re-bakes until something changes)"""
    scene, gp, arm, watch = live_scene
    item = arm.spacetime_sketch.motions[0]
    item.live_strokes = ""
    set_points(gp, arc(lift=1.0))
    bpy.context.view_layer.update()
    assert watch.catch_up(print) == []
    assert item.live_strokes == watch.fingerprint(item) and off(scene, arm, arc()) < 0.1


def test_strokes_it_cannot_use_keep_the_last_good_keys_and_are_tried_once(live_scene):
    scene, gp, arm, watch = live_scene
    keys = U.all_keys(arm)
    drawing(gp).remove_strokes()  # (every stroke deleted, as X > Strokes would)
    bpy.context.view_layer.update()
    warnings = Warnings()
    assert watch.catch_up(warnings) == []
    item = arm.spacetime_sketch.motions[0]
    assert len(warnings) == 1 and warnings[0][0] == {'WARNING'} and "kept its keys" in warnings[0][1], warnings
    assert item.live_error and item.live_error in warnings[0][1]
    after = U.all_keys(arm)
    assert after.keys() == keys.keys()
    for path, value in keys.items():
        np.testing.assert_array_equal(after[path], value)
    bpy.context.view_layer.update()
    assert watch.catch_up(warnings) == [] and len(warnings) == 1  # (the same strokes: not tried again)
    drawing(gp).add_strokes([41])  # (drawn again: baked, the message cleared)
    set_points(gp, arc(lift=1.0))
    bpy.context.view_layer.update()
    assert len(watch.catch_up(warnings)) == 1 and item.live_error == ""
    assert off(scene, arm, arc(lift=1.0)) < 0.1


def test_a_keyframe_moved_in_time_bakes_it_again(live_scene):
    """(as a Dope Sheet drag, Delete or Duplicate leave the keyframes: the motion now starts at the
    keyframe's frame)"""
    scene, gp, arm, watch = live_scene
    item = arm.spacetime_sketch.motions[0]
    item.range_mode = "drawing"
    watch.stamp(arm, item.name)
    gp.data.layers["Lines"].frames.move(1, 5)
    gp.data.update_tag()  # (the Dope Sheet tags the data it changed; the Python API's move does not)
    bpy.context.view_layer.update()
    warnings = Warnings()
    assert watch.catch_up(warnings) == [("Rig", item.name)], warnings
    assert item.live_strokes == watch.fingerprint(item)


def test_a_file_opened_with_live_motions_bakes_nothing_until_something_changes(live_scene):
    import os
    _, _, arm, watch = live_scene
    keys = U.all_keys(arm)
    path = os.path.join(U.tmp_dir(), "live-watch.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    bpy.context.view_layer.update()
    warnings = Warnings()
    assert watch.catch_up(warnings) == [] and warnings == []
    arm = bpy.data.objects["Rig"]
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[k], keys[k]) for k in keys)
    set_points(bpy.data.objects["Stroke"], arc(lift=1.0))  # (then a change: baked)
    bpy.context.view_layer.update()
    assert len(watch.catch_up(warnings)) == 1


def test_a_motion_made_in_the_panel_is_live_and_one_made_by_a_script_is_not():
    scene, gp, arm = stroke_and_rig()
    U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=FRAMES, motion="script")
    assert arm.spacetime_sketch.motions["script"].live is False  # (the command line's, a script's)
    s = bpy.context.scene.spacetime_sketch
    s.stroke, s.armature, s.from_bone, s.to_bone = gp, arm, "b0", "b2"
    assert bpy.ops.spacetime_sketch.new_motion() == {'FINISHED'}  # (the panel's New Motion, from the draft)
    made = arm.spacetime_sketch.motions[arm.spacetime_sketch.active_motion]
    assert made.name != "script" and made.live is True
    arm.spacetime_sketch.motions.remove(arm.spacetime_sketch.active_motion)
    arm.spacetime_sketch.motions.remove(0)
    assert bpy.ops.spacetime_sketch.bake() == {'FINISHED'}  # (the panel's first Bake, from the draft)
    assert len(arm.spacetime_sketch.motions) == 1 and arm.spacetime_sketch.motions[0].live is True
