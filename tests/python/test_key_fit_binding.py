"""The key fit's binding: sparse Bezier keys for (F, C) channels, checked against an independent
Bezier evaluation of the handles it returns (de Casteljau, x(t) = frame solved by bisection)."""

import numpy as np
import pytest

import spacetime_sketch_native as native


def sines(frames=250, channels=6):
    f = np.arange(frames, dtype=float)[:, None]
    c = np.arange(channels, dtype=float)[None, :]
    return (0.5 + 0.1 * c) * np.sin(2 * np.pi * f / (90 + 17 * c) + 0.7 * c)


def de_casteljau(p0, p1, p2, p3, t):
    a, b, c = p0 + t * (p1 - p0), p1 + t * (p2 - p1), p2 + t * (p3 - p2)
    d, e = a + t * (b - a), b + t * (c - b)
    return d + t * (e - d)


def bezier_curves(keys, frame_count):
    """Every frame of the curves Blender draws through the keys' control points and handles."""
    frames = keys["frames"]
    out = np.empty((frame_count, keys["values"].shape[1]))
    out[frames] = keys["values"]
    for j in range(len(frames) - 1):
        a, b = frames[j], frames[j + 1]
        x = np.arange(a + 1, b, dtype=float)
        if x.size == 0:
            continue
        xs = (float(a), keys["right_frame"][j], keys["left_frame"][j + 1], float(b))
        lo, hi = np.zeros_like(x), np.ones_like(x)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            below = de_casteljau(*xs, mid) < x
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        t = 0.5 * (lo + hi)[:, None]
        out[a + 1:b] = de_casteljau(keys["values"][j], keys["right_value"][j], keys["left_value"][j + 1],
                                    keys["values"][j + 1], t)
    return out


def check_keys(keys, dense):
    frames = keys["frames"]
    assert frames[0] == 0 and frames[-1] == len(dense) - 1
    assert np.all(np.diff(frames) > 0)
    np.testing.assert_array_equal(keys["values"], dense[frames])
    assert keys["slopes"].shape == keys["values"].shape
    # Aligned handles at one third of each neighbouring interval, on the key's tangent.
    gaps = np.diff(frames).astype(float)
    np.testing.assert_allclose(keys["right_frame"][:-1], frames[:-1] + gaps / 3, atol=1e-12)
    np.testing.assert_allclose(keys["left_frame"][1:], frames[1:] - gaps / 3, atol=1e-12)
    np.testing.assert_allclose(keys["right_value"] - keys["values"],
                               keys["slopes"] * (keys["right_frame"] - frames)[:, None], atol=1e-12)
    np.testing.assert_allclose(keys["values"] - keys["left_value"],
                               keys["slopes"] * (frames - keys["left_frame"])[:, None], atol=1e-12)


@pytest.mark.parametrize("tolerance", [1e-2, 1e-3])
def test_sine_within_tolerance_with_four_times_fewer_keys(tolerance):
    dense = sines()
    keys = native.fit_sparse_keys(dense, tolerance)
    check_keys(keys, dense)
    curves = bezier_curves(keys, len(dense))
    np.testing.assert_allclose(native.evaluate_keys(keys["frames"], keys["values"], keys["slopes"], len(dense)),
                               curves, rtol=0, atol=1e-12)
    assert np.abs(curves - dense).max() <= tolerance
    assert keys["max_error"] == pytest.approx(np.abs(curves - dense).max(), abs=1e-12)
    assert 4 * len(keys["frames"]) <= len(dense)


def test_kink_and_forced_frames():
    f = np.arange(200, dtype=float)
    dense = np.column_stack([np.abs(f - 77.3) / 30, np.cos(f / 25), np.full(200, 0.4)])
    keys = native.fit_sparse_keys(dense, 1e-3, forced_frames=[150, 20])
    check_keys(keys, dense)
    assert {20, 150} <= set(keys["frames"].tolist())
    assert np.abs(bezier_curves(keys, 200) - dense).max() <= 1e-3


def test_tolerance_zero_reproduces_every_frame():
    # Every frame becomes a key unless the curve between two keys is already exact there (two frames
    # between keys can be: the least-squares slopes then fit them exactly, to rounding, which a
    # compiler may make exactly zero), so: the curves equal the dense channels at every frame.
    dense = sines(60, 2)
    keys = native.fit_sparse_keys(dense, 0.0)
    assert len(keys["frames"]) >= 40 and keys["max_error"] == 0.0
    curves = native.evaluate_keys(keys["frames"], keys["values"], keys["slopes"], 60)
    np.testing.assert_allclose(curves, dense, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(curves[keys["frames"]], dense[keys["frames"]])


def test_bad_input_is_a_value_error():
    dense = sines(20, 2)
    with pytest.raises(ValueError, match="2D"):
        native.fit_sparse_keys(dense[:, 0], 1e-3)
    with pytest.raises(ValueError, match="tolerance"):
        native.fit_sparse_keys(dense, -1.0)
    bad = dense.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        native.fit_sparse_keys(bad, 1e-3)
    with pytest.raises(ValueError, match="outside"):
        native.fit_sparse_keys(dense, 1e-3, forced_frames=[25])
    with pytest.raises(ValueError, match="increase"):
        native.evaluate_keys([0, 5, 5, 19], np.zeros((4, 2)), np.zeros((4, 2)), 20)
