"""Bouncing and rolling from one stroke, chosen automatically, in real Blender: contacts at the
right frames with the body's base on them, a full turn through a loop, the report, forced choices."""

import json
import os
import subprocess

import bpy
import numpy as np
import pytest

import blender_util as U

CHAIN = ["b0", "b1", "b2", "b3"]


def hops_stroke(count=3, width=5.0, height=3.0, per_hop=40):
    """Parabolic hops left to right on the ground z = -3, in the plane x = 0 (index timing)."""
    n = count * per_hop + 1
    j = np.arange(n)
    k, x = j // per_hop, (j % per_hop) / per_hop
    y = width * (k + x) - 0.5 * width * count
    z = -3.0 + height * 4.0 * x * (1.0 - x)
    contacts = [(j0 / (n - 1), np.array([0.0, width * (j0 // per_hop) - 0.5 * width * count, -3.0]))
                for j0 in range(per_hop, n - 1, per_hop)]
    return np.column_stack([np.zeros(n), y, z]), contacts


def loop_stroke(r=2.0, n=400):
    s = np.linspace(0.0, 1.0, n)
    y, z = np.empty(n), np.zeros(n)
    a = 2 * np.pi * (s - 0.3) / 0.4
    inside = (s >= 0.3) & (s <= 0.7)
    y[s < 0.3] = 8.0 * s[s < 0.3] / 0.3 - 8.0
    y[inside] = r * np.sin(a[inside]) + 0.5 * r * (s[inside] - 0.3) / 0.4
    z[inside] = r * (1 - np.cos(a[inside]))
    y[s > 0.7] = 8.0 * (s[s > 0.7] - 0.7) / 0.3 + 0.5 * r
    return np.column_stack([np.zeros(n), y, z - 2.0])


def scene_with(points, delta_time=None, frames=(1, 101)):
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = frames
    camera = U.add_camera(orthographic=True)
    gp = U.add_stroke("Stroke", points, delta_time)
    arm = U.add_chain("Rig", [(0, 0, 0), (0, 0.3, 0), (0, 0.6, 0), (0, 0.9, 0), (0, 1.2, 0)])
    return scene, camera, gp, arm


def bake(scene, gp, arm, behavior="auto"):
    assert U.panel_bake(gp, arm, "b0", "b3", behavior=behavior) == {'FINISHED'}


def body_ratio(scene, camera, arm, points):
    rest_px = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, scene.frame_start))
    stroke_px = U.to_pixels(scene, camera, points)
    return (np.linalg.norm(np.diff(rest_px, axis=0), axis=1).sum()
            / np.linalg.norm(np.diff(stroke_px, axis=0), axis=1).sum()), stroke_px


def test_hops_land_their_base_on_the_contacts_at_the_right_frames(tmp_path):
    points, contacts = hops_stroke()
    scene, camera, gp, arm = scene_with(points)
    b, stroke_px = body_ratio(scene, camera, arm, points)
    length_px = np.linalg.norm(np.diff(stroke_px, axis=0), axis=1).sum()
    bake(scene, gp, arm)
    first, last = scene.frame_start, scene.frame_end
    for u, contact_ws in contacts:
        t = np.clip((u - b / 2) / (1 - b), 0, 1)
        frame = int(round(first + t * (last - first)))  # the contact's frame, within one frame
        base = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame))[0]
        want = U.to_pixels(scene, camera, [contact_ws])[0]
        assert np.linalg.norm(base - want) < 1e-3 * length_px, (u, frame)
    # In flight the body leaves the stroke and its base rises well off the ground.
    frames = [first + (last - first) * k / 6.0 for k in (1, 3, 5)]  # middles of the three hops
    ground_px = U.to_pixels(scene, camera, [[0.0, 0.0, -3.0]])[0][1]
    for frame in frames:
        base = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, int(round(frame))))[0]
        assert base[1] - ground_px > 0.5 * (U.to_pixels(scene, camera, [[0, 0, 0]])[0][1] - ground_px), frame


def centre_of_mass(points):
    """The length-weighted mean of a polyline's segment midpoints (the core's centre of mass)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return ((points[1:] + points[:-1]) * 0.5 * seg[:, None]).sum(axis=0) / seg.sum()


def drawn_top(points, u, u0, u1):
    """The top of the hop drawn between parameters u0 and u1, as an animator would point at it:
    halfway (by arc length) along the stretch of samples at least 90% as far from the chord between
    the hop's ends as the farthest one (a flat top has no single farthest point)."""
    a, b = (np.array([np.interp(x, u, points[:, k]) for k in (0, 1)]) for x in (u0, u1))
    d = b - a
    inside = np.flatnonzero((u > u0) & (u < u1))
    off = np.abs(d[0] * (points[inside, 1] - a[1]) - d[1] * (points[inside, 0] - a[0]))
    band = inside[off >= 0.9 * off.max()]
    stretch = points[band[0]:band[-1] + 1]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(stretch, axis=0), axis=1))])
    return np.array([np.interp(0.5 * arc[-1], arc, stretch[:, k]) for k in (0, 1)])


@pytest.mark.parametrize("name, range_mode", [
    ("hops2_steady", "scene"), ("hops2_bursty", "scene"), ("hops2_steady", "auto"), ("hops2_bursty", "auto"),
])
def test_a_hop_goes_where_it_was_drawn(name, range_mode):
    """Issue 11: at each hop's apex frame (mid-flight) the body line's centre of mass, as Blender
    evaluates the rig, lies on the drawn arc's top within 5% of the body's length, and no joint ever
    rises more than the body's length above the stroke's highest point. Over the scene's 250 frames,
    and over the newcomer's default, as long as the drawing (about two seconds: coarser frames)."""
    points, delta_time = U.recorded_stroke(name)
    scene, camera, gp, arm = scene_with(points, delta_time, frames=(1, 250))
    rest_px = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, 1))
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", range_mode=range_mode)
    first, last = summary.frames
    assert (first, last) == (1, 250) if range_mode == "scene" else last - first < 100
    stroke_px = U.to_pixels(scene, camera, points)
    body_px = np.linalg.norm(np.diff(rest_px, axis=0), axis=1).sum()
    highest = stroke_px[:, 1].max()
    for frame in range(first, last + 1):
        joints = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame))
        assert joints[:, 1].max() <= highest + body_px, frame
    import spacetime_sketch_native as native
    u = np.asarray(native.clean_timing(points, delta_time)[0])
    contacts = summary.contacts
    hops = 0
    for c0, c1 in zip(contacts, contacts[1:]):
        f0, f1 = c0["frame"] + 0.5 * c0["duration_frames"], c1["frame"] - 0.5 * c1["duration_frames"]
        if f1 <= f0:
            continue
        top = drawn_top(stroke_px, u, c0["u"], c1["u"])
        # Mid-flight falls between two frames: Blender's evaluation there (F-curves between frames).
        apex = 0.5 * (f0 + f1)
        centre = centre_of_mass(U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, apex)))
        assert np.linalg.norm(centre - top) < 0.05 * body_px, (apex, centre, top)
        hops += 1
    assert hops == 2


def test_a_loop_turns_the_body_through_a_full_turn():
    points = loop_stroke()
    scene, camera, gp, arm = scene_with(points, frames=(1, 201))
    bake(scene, gp, arm)
    angles = []
    for frame in range(scene.frame_start, scene.frame_end + 1):
        j = U.to_pixels(scene, camera, U.evaluated_joints_ws(scene, arm, CHAIN, frame))
        d = j[-1] - j[0]
        angles.append(np.arctan2(d[1], d[0]))
    turn = np.unwrap(angles)
    assert abs(turn.max() - turn.min() - 2 * np.pi) < 0.2 * np.pi, turn.max() - turn.min()
    assert np.abs(np.diff(turn)).max() < 0.5  # no jumps between frames


def test_recorded_pen_strokes_are_recognised():
    for name, behavior, count in [("hops2_steady", "bounce", 1), ("loops2_steady", "roll", 2),
                                  ("hops2_bursty", "bounce", 1), ("loops2_bursty", "roll", 2)]:
        points, delta_time = U.recorded_stroke(name)
        scene, camera, gp, arm = scene_with(points, delta_time)
        summary = U.bake(
            stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")
        kinds = [p["behavior"] for p in summary.parts]
        assert kinds.count(behavior) >= count, (name, kinds)
        assert behavior in summary.line()


def test_report_and_forced_choices_from_the_command_line(tmp_path):
    points, contacts = hops_stroke()
    scene, camera, gp, arm = scene_with(points)
    shot = os.path.join(U.tmp_dir(), "hops.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    report = os.path.join(U.tmp_dir(), "hops.json")
    base = [bpy.app.binary_path, "-b", shot, "--command", "spacetime_sketch", "bake", "--stroke", "Stroke",
            "--armature", "Rig", "--chain", "b0:b3", "--output", os.path.join(U.tmp_dir(), "out.blend")]
    r = subprocess.run(base + ["--report", report], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.load(open(report))
    assert [p["behavior"] for p in data["parts"]] == ["bounce"]
    interior = [c for c in data["contacts"] if scene.frame_start < c["frame"] < scene.frame_end]
    assert len(interior) == len(contacts)
    assert "bounce 1-101 (4 contacts)" in r.stdout
    # Forced: rolling needs a loop, and saying so is the whole output.
    r = subprocess.run(base + ["--behavior", "roll", "--report", report + ".2"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 1 and "no loop to roll through" in r.stderr.strip().splitlines()[-1]
    assert not os.path.exists(report + ".2")
    r = subprocess.run(base + ["--behavior", "path", "--report", report], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and [p["behavior"] for p in json.load(open(report))["parts"]] == ["path"]
