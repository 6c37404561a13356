"""Headless, from a recorded pen stroke with a real pause (issue 20, point 7): the motion's response to
the pen's pause, without the GUI. The stroke is the one Blender 5.2 kept of a simulated pen drawn in
its GUI (xdotool: fast, held still 0.8 s at the middle, slow; the core's timing test has the same 13
samples): the still samples dropped, the pause's time lands on the segment across the middle. The
same stroke as 4.3 keeps such a pause (the still samples there, in one place) too. Baked along it with
the pen's timing, the body lingers where the pen paused: its root spends on the pause the frames its
recorded time is worth (gui_util.pace_followed, what gui_test_live checks of a stroke drawn for
real); baked by arc length it crosses the pause at its length's pace. Two strokes that pen drew on a
loaded machine (its events taken in bursts) show the pause the core's burst smoothing loses (expected
to fail until the core keeps it)."""

import bpy
import numpy as np
import pytest

import blender_util as U
import gui_util as G

FRAMES = (1, 48)
CHAIN = ["b0", "b1", "b2", "b3"]
# Blender 5.2's stored stroke (tests/native/timing_test.cpp, APausesTimeKeptWhenTheStillSamplesWereDropped).
Y = [-5.965, -7.582, -6.499, -5.528, -3.959, -3.13, -1.058, 1.011, 3.029, 3.909, 5.826, 6.723, 7.953]
Z = [-1.274, -0.221, -0.952, -1.526, -2.274, -2.599, -3.009, -3.006, -2.602, -2.259, -1.31, -0.764, 0.134]
T = [0.0, 0.0, 0.001, 0.148, 0.149, 0.149, 0.285, 1.46, 1.73, 1.867, 2.144, 2.28, 2.558]

# Strokes gui_test_live's pen drew on a loaded machine (load average 5 to 6), as Blender stored them:
# its events taken in bursts (runs of samples of nearly one time, a redraw of 0.35-0.4 s apart), the
# pen's 0.8 s pause a gap of 1.2 to 1.6 s, three times the others.
BURSTY_52_Y = [-4.971, -7.822, -6.77, -5.866, -5.455, -4.782, -3.228, -2.383, -1.138, 0.818, 1.675,
    2.503, 3.577, 3.964, 4.241, 5.564, 6.394, 7.953]
BURSTY_52_Z = [-1.854, 0.006, -0.786, -1.364, -1.54, -1.934, -2.545, -2.765, -3.005, -3.014,
    -2.923, -2.752, -2.408, -2.22, -2.162, -1.506, -1.013, 0.134]
BURSTY_52_T = [0.0, 0.0002, 0.001, 0.0014, 0.0015, 0.3806, 0.3832, 0.3835, 0.3839, 2.0001, 2.0004,
    2.3869, 2.7338, 2.734, 2.7341, 3.0597, 3.0629, 3.7416]
BURSTY_43_Y = [-4.521, -4.764, -5.047, -5.33, -5.614, -5.897, -6.181, -6.464, -6.747, -7.031,
    -7.314, -7.598, -7.863, -7.81, -7.581, -7.416, -7.302, -7.148, -6.962, -6.709, -6.487, -6.307,
    -6.066, -5.817, -5.637, -5.401, -5.222, -4.991, -4.72, -4.565, -4.324, -4.145, -3.914, -3.665,
    -3.485, -3.249, -3.05, -2.836, -2.587, -2.407, -2.172, -1.923, -1.743, -1.509, -1.329, -1.093,
    -0.82, -0.667, -0.43, -0.25, -0.015, 0.235, 0.412, 0.649, 0.849, 1.063, 1.312, 1.491, 1.725,
    1.905, 2.14, 2.389, 2.569, 2.805, 3.077, 3.234, 3.469, 3.649, 3.884, 4.133, 4.313, 4.548,
    4.748, 4.967, 5.21, 5.39, 5.631, 5.81, 6.046, 6.295, 6.474, 6.698, 6.972, 7.126, 7.229, 7.355,
    7.505, 7.67, 7.922]
BURSTY_43_Z = [-1.987, -1.839, -1.666, -1.493, -1.321, -1.148, -0.975, -0.802, -0.629, -0.457,
    -0.284, -0.111, 0.074, -0.031, -0.196, -0.287, -0.43, -0.538, -0.642, -0.805, -0.953, -1.052,
    -1.206, -1.372, -1.47, -1.621, -1.72, -1.803, -1.965, -1.987, -2.118, -2.217, -2.3, -2.383,
    -2.464, -2.549, -2.568, -2.632, -2.715, -2.734, -2.798, -2.881, -2.9, -2.964, -2.983, -2.983,
    -2.983, -2.982, -3.047, -3.066, -3.066, -3.066, -3.066, -3.001, -2.983, -2.983, -2.983, -2.921,
    -2.9, -2.838, -2.817, -2.753, -2.734, -2.67, -2.579, -2.506, -2.421, -2.34, -2.255, -2.172,
    -2.091, -2.006, -1.915, -1.772, -1.674, -1.594, -1.44, -1.343, -1.192, -1.026, -0.928, -0.785,
    -0.602, -0.519, -0.386, -0.28, -0.205, -0.082, 0.169]
BURSTY_43_T = [0.0, 0.0, 0.0, 0.0001, 0.0001, 0.0001, 0.0001, 0.0002, 0.0002, 0.0002, 0.0003,
    0.0003, 0.0003, 0.0004, 0.0008, 0.0009, 0.001, 0.0011, 0.0012, 0.0012, 0.0013, 0.0014, 0.0015,
    0.0016, 0.0017, 0.0017, 0.0045, 0.0046, 0.0047, 0.0048, 0.0048, 0.4025, 0.4026, 0.4027, 0.4029,
    0.403, 0.4032, 0.4033, 0.4034, 0.4035, 0.4036, 0.4037, 0.4038, 0.4056, 0.4057, 0.4058, 0.4059,
    0.406, 0.4061, 0.4062, 0.4062, 0.4063, 1.5599, 1.5601, 1.5603, 1.5603, 1.5605, 1.5606, 1.5607,
    1.9159, 1.9161, 1.9162, 1.9164, 1.9165, 1.9166, 2.325, 2.3269, 2.3271, 2.3272, 2.3273, 2.3274,
    2.3275, 2.3276, 2.3277, 2.7236, 2.7238, 2.7238, 2.724, 2.724, 2.7241, 3.119, 3.1191, 3.1193,
    3.1194, 3.1195, 3.1195, 3.1196, 3.1197, 3.5248]


def dropped():
    """The stroke as 5.2 kept it: (points N x 3 in the plane x = 0, delta_time)."""
    return np.column_stack([np.zeros(len(Y)), Y, Z]), np.array(T)


def still():
    """The same pen as 4.3 keeps it: the pause's time on samples held still where the pen stopped
    (four more at point 6), the segment across the middle then drawn in 0.12 s."""
    points, times = dropped()
    held = 1.46 - 0.285 - 0.12  # (then the segment across the middle in 0.12 s)
    still_times = 0.285 + held * np.linspace(0.25, 1.0, 4)
    points = np.vstack([points[:7], np.repeat(points[6:7], 4, axis=0), points[7:]])
    times = np.concatenate([times[:7], still_times, times[7:] - 1.46 + still_times[-1] + 0.12])
    return points, times


def recorded(y, z, t):
    return lambda: (np.column_stack([np.zeros(len(y)), y, z]), np.array(t, float))


# The pause the core loses: its burst smoothing ("bursts smoothed" in the bake's timing note) spreads
# the pause's time over the stroke (0.12 of it left where 0.43 was recorded, in 5.2's stroke), so
# the body does not linger (what gui_test_live's pace test then sees fail). Expected to fail until
# native/src/timing.cpp keeps a pause through bursts (strict: remove the mark when it does).
BURSTS_LOSE_THE_PAUSE = pytest.mark.xfail(strict=True, reason="the core's burst smoothing spreads a pause's time")
STROKES = {"5.2 (still samples dropped)": dropped, "4.3 (still samples kept)": still,
           "5.2 bursty (drawn for real, loaded machine)": recorded(BURSTY_52_Y, BURSTY_52_Z, BURSTY_52_T),
           "4.3 bursty (drawn for real, loaded machine)": recorded(BURSTY_43_Y, BURSTY_43_Z, BURSTY_43_T)}
BURSTY = [k for k in sorted(STROKES) if "bursty" in k]
LINGER_CASES = [pytest.param(k, marks=BURSTS_LOSE_THE_PAUSE) if k in BURSTY else k for k in sorted(STROKES)]


def baked(points, times, timing):
    U.new_scene()
    U.add_camera(orthographic=True, location=(40, 0, 0), ortho_scale=24.0)  # (the Right view, as drawn)
    U.add_stroke("Stroke", points, times)
    U.add_chain("Rig", [(0, -2, 0), (0, -1, 0), (0, 0, 0), (0, 1, 0), (0, 2, 0)])
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", frames=FRAMES,
                     behavior="path", timing=timing)
    rig = bpy.data.objects["Rig"]
    bodies = np.array([U.evaluated_joints_ws(bpy.context.scene, rig, CHAIN, f)[:, 1:]
                       for f in range(FRAMES[0], FRAMES[1] + 1)])
    return summary, bodies


@pytest.mark.parametrize("stroke", sorted(STROKES))
def test_the_recorded_pause_is_found(stroke):
    points, times = STROKES[stroke]()
    pauses = G.recorded_pauses(points[:, 1:], times)
    assert len(pauses) == 1, pauses
    a, b = pauses[0]
    # (where the pen stopped: at the middle, y = 0 give or take what 5.2 dropped or a burst took)
    assert min(abs(points[a, 1]), abs(points[b, 1])) < 1.5 and times[b] - times[a] > 1.0, (pauses, times)


@pytest.mark.parametrize("stroke", LINGER_CASES)
def test_the_body_lingers_where_the_pen_paused(stroke):
    points, times = STROKES[stroke]()
    summary, bodies = baked(points, times, "pen")
    pace = G.pace_followed(points[:, 1:], times, bodies)
    (pause,) = pace["pauses"]
    why = (pace, summary.line())
    # The pause's recorded time: about 0.46 of the stroke's, some 20 of the root's frames.
    assert pause["expected"] > 15, why
    assert 0.75 * pause["expected"] <= pause["frames"] <= 1.25 * pause["expected"] + 2, why
    # Its progress along the stroke nearly stops there: per frame a small part of its mean step.
    root = np.array(pace["root along"])
    margin = 0.01 * pace["stroke length"]
    on = (root >= pause["along"][0] - margin) & (root <= pause["along"][1] + margin)
    steps = np.diff(root)
    mean_step = (root[-1] - root[0]) / (len(root) - 1)
    assert np.median(steps[on[1:] & on[:-1]]) < 0.5 * mean_step, why
    # The run after it at the pace recorded there, against the pause's: as many frames per second.
    after = pace["after the last pause"]
    per_second = after["frames"] / after["seconds"]
    assert abs(pause["frames"] - per_second * pause["seconds"]) <= 0.35 * per_second * pause["seconds"] + 1, why


@pytest.mark.parametrize("stroke", sorted(set(STROKES) - set(BURSTY)))
def test_by_arc_length_the_body_does_not_linger_there(stroke):
    """What the GUI test's check tells apart: the same stroke baked ignoring the pen's times."""
    points, times = STROKES[stroke]()
    summary, bodies = baked(points, times, "arc")
    pace = G.pace_followed(points[:, 1:], times, bodies)
    (pause,) = pace["pauses"]
    assert pause["frames"] < 0.5 * pause["expected"], (pace, summary.line())
    after = pace["after the last pause"]
    assert pause["frames"] < 0.5 * after["frames"] / after["seconds"] * pause["seconds"], (pace, summary.line())
