"""Bake All that can be cancelled (issue 14, point 5), headless in both Blenders: stopped half-way
(Esc in the GUI, a motion refused), everything is put back as it was, bit for bit: keys (handles
too), the action when the bake made one, bone settings, the stored motions. The GUI's progress and
Esc are in gui_test_bake_all.py."""

import bpy
import numpy as np
import pytest

import blender_util as U
import sketch_util as S

operations = U.addon("operations")
transaction = U.addon("transaction")
store = U.addon("store")
BakeError = U.addon("errors").BakeError
CHAINS = ("a", "b", "c")


def rig_of_three(frames=(1, 81)):
    return S.chains_rig(CHAINS, frames)


def state(arm):
    return (U.all_keys(arm), [(m.name, m.layers, m.settings, m.frames) for m in store.read(arm)],
            {b.name: b.inherit_scale for b in arm.data.bones}, {p.name: p.rotation_mode for p in arm.pose.bones})


def assert_same(a, b):
    S.assert_same_keys(a[0], b[0])
    assert a[1:] == b[1:]


def redraw(arm):
    S.redraw_chains(CHAINS)


def test_stopped_half_way_everything_is_put_back_bit_for_bit():
    arm = rig_of_three()
    operations.rebake_all(bpy.context, [arm])
    before = state(arm)
    redraw(arm)
    snapshot = transaction.Snapshot([arm])
    steps = operations.rebake_all_steps(bpy.context, [arm])
    assert next(steps) == (3, 3 * 81)
    _, name, _ = next(steps)  # one motion written on the redrawn strokes...
    changed = U.all_keys(arm)
    assert any(not np.array_equal(changed[k], before[0][k]) for k in changed)
    steps.close()  # ... then stopped (Esc)
    snapshot.restore()
    assert_same(state(arm), before)


def test_a_bake_that_made_the_action_leaves_none_when_put_back():
    arm = rig_of_three()
    assert arm.animation_data is None
    snapshot = transaction.Snapshot([arm])
    steps = operations.rebake_all_steps(bpy.context, [arm])
    next(steps)
    next(steps)
    assert arm.animation_data is not None and arm.animation_data.action is not None
    action = arm.animation_data.action.name
    steps.close()
    snapshot.restore()
    assert arm.animation_data is None and action not in bpy.data.actions


def test_bake_all_refused_half_way_writes_nothing():
    import spacetime_sketch_native as native
    arm = rig_of_three()
    operations.rebake_all(bpy.context, [arm])
    before = state(arm)
    redraw(arm)
    bpy.context.view_layer.objects.active = arm
    # The operator, as a script calls it: the second motion's solve fails after the first is written.
    steps_seen = []
    real = operations.rebake_all_steps

    def failing(context, armatures):
        for k, step in enumerate(real(context, armatures)):
            steps_seen.append(step)
            if k == 1:
                native._fail_next_solve("the solve failed on purpose")
            yield step
    operations.rebake_all_steps = failing
    try:
        with pytest.raises(RuntimeError, match="the solve failed on purpose"):
            bpy.ops.spacetime_sketch.bake_all()
    finally:
        operations.rebake_all_steps = real
    assert len(steps_seen) == 2  # (the checks, then one motion written before the failure)
    assert_same(state(arm), before)
