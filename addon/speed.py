# SPDX-License-Identifier: GPL-3.0-or-later
"""Per-point speed editing of a stroke's recorded times (issue 14, point 4), as plain arrays (numpy,
no bpy): Set Speed makes the pen faster or slower over the selected points, eased into the
unselected ones around them; Even Speed makes it constant along each run of selected points; a
stroke drawn without timing first gets an even one to edit.

times: a stroke's `delta_time` (seconds since its first point, first 0, non-decreasing); points:
its N x D positions (any space: only distances along the stroke count); selected: N booleans.
A segment (between points i and i + 1) is edited when both its ends are selected. Times are
returned as a new array; the first point stays at 0.
"""

import numpy as np

from .errors import BakeError


def _checked(points, times, selected):
    points = np.asarray(points, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    selected = np.asarray(selected, dtype=bool)
    n = len(points)
    if n < 2 or len(times) != n or len(selected) != n:
        raise BakeError(f"a stroke's speed needs 2 or more points with a time each ({n} points, {len(times)} times)")
    if not np.isfinite(times).all() or (np.diff(times) < 0).any():
        raise BakeError("the stroke's recorded times go backwards or are not numbers: it cannot be re-timed")
    segments = selected[:-1] & selected[1:]
    if not segments.any():
        raise BakeError("select two or more neighbouring points of the stroke (in edit mode) to set their speed")
    return points, times, segments


def _lengths(points):
    return np.linalg.norm(np.diff(points, axis=0), axis=1)


def even_timing(points, duration):
    """Times at constant speed along the stroke, `duration` seconds in all (for a stroke drawn
    without timing)."""
    lengths = _lengths(np.asarray(points, dtype=np.float64))
    total = lengths.sum()
    if not total > 0.0:
        raise BakeError("the stroke has no length: it cannot be timed")
    return np.concatenate([[0.0], np.cumsum(lengths)]) * (float(duration) / total)


def segment_weights(points, segments, falloff):
    """How much each segment is edited: 1 when selected; else easing (smoothstep) from 1 to 0 over
    `falloff` of arc length away from the nearest selected segment (0 falloff: no easing)."""
    lengths = _lengths(points)
    middle = np.concatenate([[0.0], np.cumsum(lengths)])[:-1] + 0.5 * lengths  # (arc length at each middle)
    chosen = middle[segments]
    # Along the stroke, from each segment's middle to the nearest selected segment's nearer end.
    gap = np.abs(middle[:, None] - chosen[None, :]) - 0.5 * lengths[segments][None, :]
    gap = np.maximum(gap.min(axis=1), 0.0)
    if falloff > 0.0:
        x = np.clip(1.0 - gap / falloff, 0.0, 1.0)
        weights = x * x * (3.0 - 2.0 * x)
    else:
        weights = np.zeros(len(lengths))
    weights[segments] = 1.0
    return weights


def set_speed(points, times, selected, factor, falloff=None):
    """The pen `factor` times as fast over the selected segments (2: twice as fast, half the time;
    0.5: half as fast), eased into the unselected ones over `falloff` of arc length on each side
    (default: half the selection's length). Returns the new times."""
    points, times, segments = _checked(points, times, selected)
    if not (np.isfinite(factor) and factor > 0.0):
        raise BakeError(f"a speed factor must be a positive number, not {factor}")
    if falloff is None:
        falloff = 0.5 * _lengths(points)[segments].sum()
    weights = segment_weights(points, segments, float(falloff))
    steps = np.diff(times) / (1.0 + (float(factor) - 1.0) * weights)
    return np.concatenate([[0.0], np.cumsum(steps)])


def even_speed(points, times, selected):
    """Constant speed along each run of selected segments, each run taking the time it took before
    (the times outside the runs do not move). Returns the new times."""
    points, times, segments = _checked(points, times, selected)
    lengths = _lengths(points)
    steps = np.diff(times).copy()
    k, m = 0, len(segments)
    while k < m:
        if not segments[k]:
            k += 1
            continue
        end = k
        while end < m and segments[end]:
            end += 1
        run = slice(k, end)
        length = lengths[run].sum()
        if length > 0.0:
            steps[run] = steps[run].sum() * lengths[run] / length
        k = end
    return np.concatenate([[0.0], np.cumsum(steps)])
