"""Looping key lines (issue 13, point 3's loop: a flap), in real Blender through the installed
extension: three key lines over frames 1-11 with Loop 15 repeat every 15 frames. Measured on
Blender's evaluation of the baked rig: the pose at frame f is the pose at f + 15 and f + 30; at
each key's frame, in every period, the joints lie on its key line; the motion runs on smoothly
from the last key to the next period's first (no hold, no kink at the seam); a loop shorter than
the keys' span, or on a space-time curve, is refused in one line.
"""

import numpy as np
import pytest

import blender_util as U
from sketch_util import draw, hump, joints_px

FRAMES = (1, 46)
KEYS = {1: hump(y0=-2, y1=2, z=0, height=0.0), 6: hump(y0=-2, y1=2, z=0, height=1.5),
        11: hump(y0=-2, y1=2, z=0, height=-1.0)}


def flap(loop=15.0):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FRAMES
    cam = U.add_camera(orthographic=True, location=(20, 0, 0))
    for frame, line in KEYS.items():
        draw("Stroke", "Lines", frame, line)
    arm = U.add_chain("Rig", [(0, -2, 0), (0, -1, 0), (0, 0, 0), (0, 1, 0), (0, 2, 0)])
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", lines="keys", loop=loop)
    return scene, cam, arm, summary


def test_key_lines_loop_every_period_through_each_key_and_smoothly_across_the_seam():
    scene, cam, arm, _ = flap()
    px = np.array([joints_px(scene, cam, arm, f) for f in range(FRAMES[0], FRAMES[1] + 1)])
    np.testing.assert_allclose(px[:-15], px[15:], atol=1e-3)  # (pixels) every 15 frames the same
    for frame, line in KEYS.items():
        line_px = U.to_pixels(scene, cam, line)
        for period in (0, 15, 30):
            at = px[frame - 1 + period]
            for p in (at[0], at[-1]):  # the ends on the key line's ends (matched end to end)
                assert min(np.linalg.norm(line_px[[0, -1]] - p, axis=1)) < 1.0, (frame, period)
    # Across the seam (frame 11 to 16) it moves on, and its speed has no jump at frame 16.
    assert np.abs(px[12] - px[10]).max() > 2.0
    speed = np.linalg.norm(np.diff(px, axis=0), axis=2).max(axis=1)  # per step
    assert abs(speed[15] - speed[14]) < 0.35 * max(speed[14], speed[15]) + 0.5


@pytest.mark.parametrize("loop, words", [(8.0, ["span frames 1-11", "a loop of 8 frames must be longer"])])
def test_a_loop_shorter_than_the_keys_is_refused(loop, words):
    scene, cam, arm, _ = flap(loop=0.0)
    keys = U.all_keys(arm)
    with pytest.raises(U.addon("errors").BakeError) as info:
        U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", lines="keys", loop=loop)
    assert "\n" not in str(info.value) and all(w in str(info.value) for w in words), str(info.value)
    after = U.all_keys(arm)
    assert after.keys() == keys.keys() and all(np.array_equal(after[c], keys[c]) for c in keys)
