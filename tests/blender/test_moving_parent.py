"""A body line whose parent moves (issue 13, point 4's groundwork: a wing on a flying body, an arm on
a baked spine), in real Blender through the installed extension. The rig: a chain b0..b3 baked
along the arc of sketch_util (so b1 travels and turns), and a branch w0, w1 hanging off b1. A second
motion on w0..w1 from key lines drawn in world space: at each key's frame, Blender's evaluation puts
the branch on its key line, although b1 is somewhere else at every key, because the line is matched
in each frame's pose of its moving parent. With the parent still, nothing changes (no stepping).
"""

import numpy as np

import blender_util as U
from sketch_util import FIRST, LAST, arc_scene_with, draw, straight

KEY_FRAMES = (FIRST, 21, LAST)
KEYS = [straight((0, -3.0, 4.0), 0.9, length=2.0), straight((0, 0.5, 5.0), 0.2, length=2.0),
        straight((0, 3.0, 3.5), -0.6, length=2.0)]


def rig_with_branch(bake_main=True):
    scene, arm = arc_scene_with([dict(name="w0", head=(0.0, 1.6, 0.0), tail=(0.0, 1.6, 1.0), parent="b1"),
                                 dict(name="w1", head=(0.0, 1.6, 1.0), tail=(0.0, 1.6, 2.0), parent="w0",
                                      connect=True)], bake=bake_main)
    for frame, line in zip(KEY_FRAMES, KEYS):
        draw("Wing", "Keys", frame, line)
    return scene, arm


def branch_joints(scene, arm, frame):
    scene.frame_set(frame)
    m = arm.matrix_world
    p = arm.pose.bones
    return np.array([m @ p["w0"].head, m @ p["w1"].head, m @ p["w1"].tail])[:, 1:]  # the view plane: (y, z)


def test_a_line_on_a_moving_parent_lies_on_its_key_lines_at_their_frames():
    scene, arm = rig_with_branch()
    moved = [branch_joints(scene, arm, f)[0] for f in KEY_FRAMES]
    assert np.linalg.norm(moved[0] - moved[2]) > 1.0  # (b1 really travels between the keys)
    summary = U.bake(stroke="Wing", armature="Rig", from_bone="w0", to_bone="w1", lines="keys")
    assert any("moves over the motion's frames" in n for n in summary.notes), summary.notes
    for frame, line in zip(KEY_FRAMES, KEYS):
        joints = branch_joints(scene, arm, frame)
        want = line[:, 1:][[0, len(line) // 2, -1]]  # (two bones of length 1: the ends and the middle)
        assert np.abs(joints - want).max() < 2e-3 * 2.0, (frame, joints, want)


def test_with_the_parent_still_nothing_is_stepped():
    scene, arm = rig_with_branch(bake_main=False)
    summary = U.bake(stroke="Wing", armature="Rig", from_bone="w0", to_bone="w1", lines="keys")
    assert not any("moves over the motion's frames" in n for n in summary.notes), summary.notes
    for frame, line in zip(KEY_FRAMES, KEYS):
        joints = branch_joints(scene, arm, frame)
        assert np.abs(joints - line[:, 1:][[0, len(line) // 2, -1]]).max() < 2e-3 * 2.0, frame
