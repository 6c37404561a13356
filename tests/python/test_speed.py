"""Per-point speed editing (issue 14 point 4): the times Set Speed and Even Speed give, on plain arrays."""

import numpy as np
import pytest

from spacetime_sketch.errors import BakeError
from spacetime_sketch.speed import even_speed, even_timing, segment_weights, set_speed


def stroke(n=41):
    x = np.linspace(0.0, 10.0, n)
    return np.column_stack([x, np.sin(x)])  # uneven lengths per segment


def pen_times(points):
    """A pen slower towards the end (seconds since the first point)."""
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(lengths * np.linspace(0.05, 0.2, len(lengths)))])


def selection(n, first, last):
    s = np.zeros(n, bool)
    s[first:last + 1] = True
    return s


def test_set_speed_makes_the_selection_faster_and_eases_into_the_rest():
    p = stroke()
    t = pen_times(p)
    sel = selection(len(p), 15, 25)  # segments 15..24
    new = set_speed(p, t, sel, 2.0)
    old_steps, new_steps = np.diff(t), np.diff(new)
    np.testing.assert_allclose(new_steps[15:25], old_steps[15:25] / 2.0)  # twice as fast: half the time
    assert new[0] == 0.0 and (new_steps > 0).all()
    # Eased: the factor falls smoothly from 2 to 1 on each side, and is 1 beyond the falloff.
    ratio = old_steps / new_steps
    assert np.all(np.diff(ratio[:16]) >= -1e-12) and np.all(np.diff(ratio[24:]) <= 1e-12)
    assert 1.0 < ratio[14] < 2.0 and 1.0 < ratio[25] < 2.0
    np.testing.assert_allclose(ratio[:8], 1.0)
    np.testing.assert_allclose(ratio[33:], 1.0)
    # Slower by 0.5 is the inverse where selected.
    np.testing.assert_allclose(np.diff(set_speed(p, t, sel, 0.5))[15:25], old_steps[15:25] * 2.0)


def test_no_falloff_changes_only_the_selection():
    p = stroke()
    t = pen_times(p)
    new = set_speed(p, t, selection(len(p), 10, 20), 3.0, falloff=0.0)
    steps, old = np.diff(new), np.diff(t)
    np.testing.assert_allclose(steps[10:20], old[10:20] / 3.0)
    np.testing.assert_allclose(np.delete(steps, range(10, 20)), np.delete(old, range(10, 20)))


def test_weights_are_one_on_the_selection_and_zero_far_from_it():
    p = stroke()
    segments = selection(len(p), 15, 25)[:-1] & selection(len(p), 15, 25)[1:]
    w = segment_weights(p, segments, falloff=1.0)
    assert (w[segments] == 1.0).all() and w[0] == 0.0 and w[-1] == 0.0
    assert ((w >= 0.0) & (w <= 1.0)).all()


def test_even_speed_is_constant_along_each_run_and_keeps_its_time():
    p = stroke()
    t = pen_times(p)
    sel = selection(len(p), 5, 12) | selection(len(p), 25, 35)
    new = even_speed(p, t, sel)
    lengths = np.linalg.norm(np.diff(p, axis=0), axis=1)
    speed = lengths / np.diff(new)
    for a, b in ((5, 12), (25, 35)):
        np.testing.assert_allclose(speed[a:b], speed[a], rtol=1e-12)  # constant along the run
        assert new[b] - new[a] == pytest.approx(t[b] - t[a])           # the run takes its time
    # Outside the runs nothing moves: each point's time is as before.
    for k in list(range(0, 6)) + list(range(12, 26)) + list(range(35, len(p))):
        assert new[k] == pytest.approx(t[k]), k


def test_a_stroke_without_timing_gets_an_even_one():
    p = stroke()
    t = even_timing(p, 2.5)
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.5)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(speed, speed[0])


@pytest.mark.parametrize("times, sel, factor, message", [
    (None, "none", 2.0, "select two or more neighbouring points"),
    (None, "one", 2.0, "select two or more neighbouring points"),
    ("backwards", "run", 2.0, "go backwards"),
    (None, "run", 0.0, "a speed factor must be a positive number"),
    (None, "run", float("nan"), "a speed factor must be a positive number"),
])
def test_bad_input_is_one_clear_error(times, sel, factor, message):
    p = stroke()
    t = pen_times(p)
    if times == "backwards":
        t = t.copy()
        t[20] = t[19] - 0.1
    s = {"none": np.zeros(len(p), bool), "one": selection(len(p), 7, 7), "run": selection(len(p), 5, 9)}[sel]
    with pytest.raises(BakeError, match=message):
        set_speed(p, t, s, factor)
    if factor == 2.0:
        with pytest.raises(BakeError, match=message):
            even_speed(p, t, s)
