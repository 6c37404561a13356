"""A single long Bake that can be cancelled (issue 14, point 5), headless in both Blenders: the
panel's Bake of a long motion solves it a few hundred frames a step (operations.rebake_steps) and
writes its keys at the last step. Stopped before that (Esc in the GUI), nothing is written, bit for
bit: keys (handles too), the action, bone settings, the stored motions; left to run, its keys are
the one-shot bake's to the bit, however the frames were stepped. The GUI's progress and Esc are in
gui_test_bake_all.py."""

import bpy
import numpy as np
import pytest

import blender_util as U
import sketch_util as S

operations = U.addon("operations")
transaction = U.addon("transaction")
store = U.addon("store")
BakeError = U.addon("errors").BakeError
FRAMES = (1, 3000)


def state(arm):
    return (U.all_keys(arm), [(m.name, m.layers, m.settings, m.frames) for m in store.read(arm)],
            {b.name: b.inherit_scale for b in arm.data.bones}, {p.name: p.rotation_mode for p in arm.pose.bones},
            arm.spacetime_sketch.active_motion)


def assert_same(a, b):
    S.assert_same_keys(a[0], b[0])
    assert a[1:] == b[1:]


def long_chain(frames=FRAMES):
    return S.chains_rig(("a",), frames)


def test_a_long_bake_stopped_half_way_writes_nothing():
    arm = long_chain()
    operations.rebake(bpy.context, arm, "a")
    before = state(arm)
    S.redraw_chains(("a",))  # (a bake now writes other keys)
    steps = operations.rebake_steps(bpy.context, arm, "a")
    assert next(steps) == FRAMES[1] - FRAMES[0] + 1
    assert [next(steps) for _ in range(4)] == [500, 1000, 1500, 2000]  # (a few hundred frames a step)
    assert_same(state(arm), before)  # (nothing written while solving)
    steps.close()  # (Esc)
    assert_same(state(arm), before)
    # Left to run, the redrawn strokes' keys: the stop was before anything changed.
    operations.rebake(bpy.context, arm, "a")
    assert U.all_keys(arm).keys() == before[0].keys()
    assert any(not np.array_equal(U.all_keys(arm)[k], before[0][k]) for k in before[0])


def test_a_first_bake_stopped_half_way_makes_no_action():
    arm = long_chain()
    assert arm.animation_data is None
    steps = operations.rebake_steps(bpy.context, arm, "a")
    next(steps)
    next(steps)
    steps.close()
    assert arm.animation_data is None
    assert [m.name for m in store.read(arm)] == ["a"]


def test_bad_input_is_refused_before_the_first_step():
    arm = long_chain()
    bpy.data.objects.remove(bpy.data.objects["Stroke.a"])
    with pytest.raises(BakeError):
        next(operations.rebake_steps(bpy.context, arm, "a"))
    assert arm.animation_data is None


def run_out(steps):
    """The steps to their end: (what each yielded, the BakeSummary returned)."""
    seen = []
    while True:
        try:
            seen.append(next(steps))
        except StopIteration as end:
            return seen, end.value


def stepped_and_one_shot(arm, name, step_frames):
    """The motion baked in steps and at once, each from the same state: (each's state, summaries)."""
    snapshot = transaction.Snapshot([arm])
    one_shot = operations.rebake(bpy.context, arm, name)
    at_once = state(arm)
    snapshot.restore()
    seen, stepped = run_out(operations.rebake_steps(bpy.context, arm, name, step_frames=step_frames))
    frames = seen[0]
    assert seen[1:] == [min(frames, k * step_frames) for k in range(1, -(-frames // step_frames) + 1)]
    assert (stepped.keys, stepped.fallbacks, stepped.body_ratio) == (one_shot.keys, one_shot.fallbacks,
                                                                      one_shot.body_ratio)
    np.testing.assert_array_equal(stepped.joints_as, one_shot.joints_as)
    return state(arm), at_once


def test_baked_in_steps_the_keys_are_the_one_shot_bakes():
    arm = long_chain()
    for step_frames in (250, 7, 2999, 5000):
        stepped, at_once = stepped_and_one_shot(arm, "a", step_frames)
        assert_same(stepped, at_once)


def test_sparse_keys_and_a_twist_baked_in_steps_are_the_one_shot_bakes():
    arm = long_chain((1, 2400))
    operations.add_twist(bpy.context, arm, "a", [(0.0, 1, 0.0), (1.0, 1200, 60.0), (0.5, 2400, -30.0)])
    operations.set_settings(bpy.context, arm, "a", bake=False, keys="sparse")
    stepped, at_once = stepped_and_one_shot(arm, "a", 250)
    assert_same(stepped, at_once)
    assert len(next(iter(at_once[0].values()))) < 2400  # (sparse keys)


def test_a_moving_camera_baked_in_steps_is_the_one_shot_bake():
    # (each frame's view its own: the stack built again for each, in whichever step the frame is)
    _, _, arm, _ = S.build(scene_frames=(1, 120), camera="moving")
    name = store.names(arm)[0]
    stepped, at_once = stepped_and_one_shot(arm, name, 13)
    assert_same(stepped, at_once)
