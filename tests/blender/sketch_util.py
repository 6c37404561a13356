"""Scenes and measurements for the over-sketching tests (test code, not shipped).

The scene: an orthographic camera looking at the plane x = 0 from +X (screen right = +Y, up = +Z),
a chain of four bones of uneven rest lengths, and a motion baked from an arc (a space-time curve),
from key lines, or from one key line (a body standing still). Measurements read Blender's own
evaluation of the baked rig (evaluated joints through the camera, in pixels) and its F-curves.
"""

import bpy
import numpy as np

import blender_util as U

CHAIN = ["b0", "b1", "b2", "b3"]
HEADS = [(0, 0, 0), (0, 1, 0), (0, 2.2, 0), (0, 3, 0), (0, 4, 0)]  # rest lengths 1, 1.2, 0.8, 1
MOTION = "b0-b3"
FIRST, LAST = 1, 41


def ops():
    return U.addon("operations")


def arc(top=3.0, bend=0.1, half=7.0, n=40):
    """The base: an arc in the plane x = 0, from y = -half to y = half."""
    y = np.linspace(-half, half, n)
    return np.column_stack([np.zeros(n), y, top - bend * y ** 2])


def hump(y0=-2.0, y1=2.2, z=1.6, height=1.3, tilt=0.0, n=25):
    """A key drawn over the body: a bump, from y0 to y1."""
    y = np.linspace(y0, y1, n)
    return np.column_stack([np.zeros(n), y, z + tilt * (y - y0) + height * np.sin(np.pi * (y - y0) / (y1 - y0))])


def near_curve_key():
    """A key above the arc's right part: nearest to it about y = 3, bending away."""
    y = np.linspace(1.0, 5.0, 25)
    return np.column_stack([np.zeros_like(y), y, 3.0 - 0.1 * y ** 2 + 0.5 + 0.15 * (y - 3.0) ** 2])


def straight(start, angle, length=4.0, n=9):
    d = np.array([0.0, np.cos(angle), np.sin(angle)])
    return np.array(start, dtype=float) + np.linspace(0.0, length, n)[:, None] * d


def draw(name, layer, frame, points, location=None):
    """The stroke drawn on Grease Pencil object `name`'s layer at `frame`, world points (object,
    layer and keyframe made when missing, the object at `location`; a keyframe there is drawn anew)."""
    obj = bpy.data.objects.get(name)
    if obj is None:
        obj = bpy.data.objects.new(name, U.gp_collection().new(name))
        bpy.context.scene.collection.objects.link(obj)
        if location is not None:
            obj.location = location
            bpy.context.view_layer.update()
    points = np.asarray(points) - np.array(obj.matrix_world.translation)  # (the object is only moved)
    lay = next((x for x in obj.data.layers if x.name == layer), None) or obj.data.layers.new(layer)
    if any(f.frame_number == frame for f in lay.frames):
        lay.frames.remove(frame)
    drawing = lay.frames.new(frame).drawing
    points = np.asarray(points, dtype=np.float32)
    drawing.add_strokes([len(points)])
    drawing.attributes["position"].data.foreach_set("vector", points.ravel())
    return obj


def build(base="curve", scene_frames=(FIRST, LAST), camera="orthographic", **settings):
    """The scene with a motion baked: base "curve" (the arc), "keys" or "bent keys" (three key lines
    at the first, middle and last frames) or "still" (one key line: a body standing still), seen through an
    orthographic camera, a perspective one, or a perspective one that moves ("moving"). settings:
    the bake's (frames: the motion's own range). Returns (scene, camera, armature, summary)."""
    frames = scene_frames
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = frames
    cam = U.add_camera(orthographic=camera == "orthographic", location=(20 if camera == "orthographic" else 32, 0, 0))
    if camera == "moving":
        for frame, location in ((frames[0], (30, -3, -1)), (frames[1], (34, 3, 1))):
            cam.location = location
            cam.keyframe_insert("location", frame=frame)
    if base == "curve":
        U.add_stroke("Stroke", arc())
    elif base in ("keys", "bent keys"):
        middle = (frames[0] + frames[1]) // 2
        for frame, line in zip((frames[0], middle, frames[1]), key_lines(bent=base == "bent keys")):
            draw("Stroke", "Lines", frame, line)
        settings.setdefault("lines", "keys")
    else:
        U.add_stroke("Stroke", straight((0, -2, 0), 0.3))
        settings.setdefault("lines", "keys")
    arm = U.add_chain("Rig", HEADS)
    summary = U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3", **settings)
    return scene, cam, arm, summary


def arc_scene_with(more_bones, bake=True):
    """The arc (Stroke) seen by the orthographic camera from +X, and a rig of the chain b0..b3 (HEADS,
    connected) with `more_bones` besides (R.add_armature's bone dicts), its motion b0-b3 baked along
    the arc unless bake is False. Returns (scene, armature)."""
    import rig_util as R
    scene = U.new_scene()
    scene.frame_start, scene.frame_end = FIRST, LAST
    U.add_camera(orthographic=True, location=(20, 0, 0))
    U.add_stroke("Stroke", arc())
    bones = [dict(name=n, head=HEADS[k], tail=HEADS[k + 1], parent=CHAIN[k - 1] if k else None, connect=bool(k))
             for k, n in enumerate(CHAIN)]
    arm = R.add_armature("Rig", bones + list(more_bones))
    if bake:
        U.bake(stroke="Stroke", armature="Rig", from_bone="b0", to_bone="b3")
    return scene, arm


def key_lines(bent=False):
    """Three key lines: straight, or bent."""
    if bent:
        return [hump(y0=-5, y1=-1, z=-2, height=1.0), hump(y0=-2, y1=2, z=0, height=-1.5),
                hump(y0=1, y1=5, z=-1, height=2.0)]
    return [straight((0, -5, -2), 0.2), straight((0, -2, 0), 1.0), straight((0, 2, -1), -0.4)]


def add_key(arm, frame, points, gp="Sketch", layer="Over", location=None, **kw):
    draw(gp, layer, frame, points, location)
    return ops().add_key(bpy.context, arm, MOTION, gp, layer, frame, **kw)


# --- Measurements ---------------------------------------------------------------------------------

def joint_s(arm):
    """The joints' parameters along the line: by the bones' rest lengths."""
    lengths = np.array([arm.data.bones[n].length for n in CHAIN])
    return np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()


def joints_px(scene, cam, arm, frame):
    """Blender's evaluated joints at a frame (a fractional one: at its subframe), in pixels."""
    whole = int(np.floor(frame))
    scene.frame_set(whole, subframe=float(frame - whole))
    m = arm.matrix_world
    bones = [arm.pose.bones[n] for n in CHAIN]
    return U.to_pixels(scene, cam, np.array([m @ b.head for b in bones] + [m @ bones[-1].tail]))


def motion_px(scene, cam, arm, frames):
    """Blender's evaluated joints in pixels at each frame: F x J x 2."""
    return np.array([joints_px(scene, cam, arm, f) for f in frames])


def arc_fractions(points):
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return d / d[-1], d[-1]


def distance_to_polyline(points, polyline):
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    out = np.empty(len(points))
    for k, p in enumerate(points):
        x = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        out[k] = np.linalg.norm(a + x[:, None] * ab - p, axis=1).min()
    return out


def off_stroke(scene, cam, arm, frame, stroke_ws, reversed_=False):
    """How far Blender's joints at `frame` are from lying on the stroke as the camera sees it, over
    the stroke's length in pixels: (their largest distance to the stroke's polyline, their largest
    distance from where matching end to end puts them: at their arc-length fractions from the
    stroke's first point, or from its last when reversed_)."""
    got = joints_px(scene, cam, arm, frame)  # (the scene now at that frame, and its camera)
    stroke = U.to_pixels(scene, cam, stroke_ws)
    along = stroke[::-1] if reversed_ else stroke
    u, length = arc_fractions(along)
    want = U.polyline_at(along, u, joint_s(arm))
    return distance_to_polyline(got, stroke).max() / length, np.linalg.norm(got - want, axis=1).max() / length


def assert_on_stroke(scene, cam, arm, frame, stroke_ws, reversed_=False, tolerance=1e-3):
    near, matched = off_stroke(scene, cam, arm, frame, stroke_ws, reversed_)
    assert near < tolerance and matched < tolerance, (frame, near, matched)


def keys_at(keys, frames):
    """The keys at those frames (every F-curve's (frame, value) rows there)."""
    frames = np.asarray(list(frames), dtype=np.float32)
    return {k: v[np.isin(v[:, 0], frames)] for k, v in keys.items()}


def assert_same_keys(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=str(k))


def frames_differing(a, b):
    """The frames at which some F-curve's key differs between two bakes of the same channels."""
    assert a.keys() == b.keys()
    out = set()
    for k in a:
        assert np.array_equal(a[k][:, 0], b[k][:, 0]), k
        out |= set(a[k][a[k][:, 1] != b[k][:, 1], 0].astype(int).tolist())
    return out


def stored_keys(arm, layer="Over"):
    return U.addon("store").read_motion(arm, MOTION).layer(layer).keys


def chains_rig(prefixes, frames, fresh_scene=True):
    """One armature "Rig" with a chain of three bones per prefix (a0-a2, b0-b2, ...) side by side,
    each with a motion (named after its prefix, frames of its own) along an arc on its own Grease
    Pencil object "Stroke.<prefix>", stored, not baked; an orthographic camera. fresh_scene: a new
    scene (headless), else the current one emptied (the GUI: its window's screen must stay)."""
    if fresh_scene:
        scene = U.new_scene()
    else:
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    U.add_camera(orthographic=True)
    data = bpy.data.armatures.new("Rig")
    arm = bpy.data.objects.new("Rig", data)
    scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    for k, prefix in enumerate(prefixes):
        previous = None
        for i in range(3):
            bone = data.edit_bones.new(f"{prefix}{i}")
            bone.head, bone.tail = (0, 0.5 * i, 2.0 * k), (0, 0.5 * (i + 1), 2.0 * k)
            bone.parent, bone.use_connect = previous, previous is not None
            previous = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    for k, prefix in enumerate(prefixes):
        draw(f"Stroke.{prefix}", "Lines", 1, arc(top=3.0 + 2.0 * k))
        ops().create_motion(bpy.context, f"Stroke.{prefix}", "Rig", f"{prefix}0", f"{prefix}2", motion=prefix,
                            frames=frames)
    return arm


def redraw_chains(prefixes):
    """chains_rig's strokes drawn anew, lower: a bake then writes other keys."""
    for k, prefix in enumerate(prefixes):
        draw(f"Stroke.{prefix}", "Lines", 1, arc(top=1.0 + 2.0 * k, bend=0.05))
