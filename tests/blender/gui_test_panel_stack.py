"""In Blender's GUI: the panel shows the motion stack (issue 10, point 3). The sidebar lists the
armature's motions and the active motion's layers; the panel's draw runs without error with no
armature, an armature without motions, and one with two motions and several layers (screenshots of
what Blender drew, read back); the Settings sub-panel shows the active motion's settings; every
button of the panel (new, remove, bake, bake all, add/remove/move/mute a layer, rename, copy to,
over-sketch) is one undo step that Ctrl+Z takes back whole, stored stack and keys together, and redo
brings back; a muted layer does not apply.

live() runs first, with Blender's event loop: it draws the sidebar in the states above (each panel's
draw and each list's draw_item wrapped to count calls, keep errors and record the properties drawn),
takes screenshots (ImageMagick's import, kept in the test's tmp dir under screenshots/) and reads them
back, and acts as a user with xdotool: double-clicks a list row, types a name, clicks a layer's mute
icon and sub-panels' headers, presses Ctrl+Z and Ctrl+Shift+Z. Where to click is found on screen:
an item renamed (or a sub-panel hidden) from Python shows which rows of the sidebar it is drawn on.
The tests check what it saw, then drive the operators as the panel's buttons do (the 3D view's
context, each call its own undo step)."""

import collections
import os
import traceback

import bpy
import numpy as np
import pytest

import blender_util as U
import gui_util as G
from gui_util import click, crop, in_view, park, press, screenshot, shots_dir, to_screen, view3d, xdotool

ui = U.addon("ui")

PANELS = ("SPACETIME_SKETCH_PT_bake", "SPACETIME_SKETCH_PT_layers", "SPACETIME_SKETCH_PT_settings",
          "SPACETIME_SKETCH_PT_more_settings", "SPACETIME_SKETCH_PT_new", "SPACETIME_SKETCH_PT_copy")
LISTS = ("SPACETIME_SKETCH_UL_motions", "SPACETIME_SKETCH_UL_layers", "SPACETIME_SKETCH_UL_keys")
A, B = "b0-b3", "c0-c2"  # the two motions of Rig


# --- The GUI ---------------------------------------------------------------------------------------

def push(message):
    with in_view():
        bpy.ops.ed.undo_push(message=message)


def undo():
    with in_view():
        assert bpy.ops.ed.undo() == {'FINISHED'}


def redo():
    with in_view():
        assert bpy.ops.ed.redo() == {'FINISHED'}


# --- Scenes ----------------------------------------------------------------------------------------

def arc(lift, n=30, width=7.0):
    y = np.linspace(-width, width, n)
    return np.column_stack([np.zeros(n), y, lift - 0.08 * y ** 2])


def segment(a, b, n=12):
    return np.linspace(a, b, n)


def add_bones(arm, prefix, heads):
    """A chain prefix0.. of its own (no parent) in an armature."""
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    parent = None
    for k in range(len(heads) - 1):
        bone = arm.data.edit_bones.new(f"{prefix}{k}")
        bone.head, bone.tail, bone.parent = heads[k], heads[k + 1], parent
        bone.use_connect = parent is not None
        parent = bone
    bpy.ops.object.mode_set(mode='OBJECT')


def build(armature=True):
    """40 frames, an orthographic camera, two strokes (Stroke, Low); with armature: Rig (chains
    b0..b3 and c0..c2, apart) and Other (d0..d2, to copy to). Not U.new_scene(): reloading the home
    file under a live UI would swap the window's screen."""
    with in_view():
        if bpy.context.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        for data in (bpy.data.actions, bpy.data.armatures, U.gp_collection()):
            for item in list(data):
                if not item.users:
                    data.remove(item)
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 40
        scene.frame_set(1)
        s = scene.spacetime_sketch
        s.stroke = s.armature = s.camera = s.copy_armature = None
        s.from_bone = s.to_bone = s.copy_from = s.copy_to = ""
        U.add_camera(orthographic=True)
        U.add_stroke("Stroke", arc(2.0))
        U.add_stroke("Low", arc(-2.5))
        if armature:
            rig = U.add_chain("Rig", [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 4, 0)])
            add_bones(rig, "c", [(0, 0, -4), (0, 1, -4), (0, 2, -4), (0, 3, -4)])
            U.add_chain("Other", [(0, 0, 4), (0, 1, 4), (0, 2, 4), (0, 3, 4)], location=(0, 0, 0))
            other = bpy.data.objects["Other"]
            for k in range(3):
                other.data.bones[f"b{k}"].name = f"d{k}"
            bpy.context.view_layer.objects.active = rig
            rig.select_set(True)
        bpy.ops.ed.undo_push(message="scene built")


def draw_on(gp_name, layer_name, frame, points):
    """A stroke added to a Grease Pencil layer's keyframe at `frame` (made when missing), as a pen
    stroke would leave it."""
    gp = bpy.data.objects[gp_name]
    layer = next(x for x in gp.data.layers if x.name == layer_name)
    keyframe = next((f for f in layer.frames if f.frame_number == frame), None) or layer.frames.new(frame)
    G.add_stroke_to(keyframe.drawing, points)


def new_motion(stroke, from_bone, to_bone, **settings):
    """The panel's New Motion from the draft fields (set as the panel's fields do, each edit its step)."""
    s = bpy.context.scene.spacetime_sketch
    s.stroke, s.from_bone, s.to_bone = bpy.data.objects[stroke], from_bone, to_bone
    push("draft")
    assert press("new_motion") == {'FINISHED'}
    rig = bpy.data.objects["Rig"]
    m = rig.spacetime_sketch.motions[rig.spacetime_sketch.active_motion]
    for key, value in settings.items():
        setattr(m, key, value)
    if settings:
        push("settings")
    return m.name


def stacked():
    """build() and Rig's two motions: A (b0-b3 on Stroke, arc-length timing) with a base and two
    over-sketch layers (Over-sketch: keys at 12 and 24; Over-sketch.001: keys at 24 and 32, the
    one at 24 drawn elsewhere, so their order matters), B (c0-c2 on Low, pen timing) with its base
    only; A active; both baked."""
    build()
    assert new_motion("Stroke", "b0", "b3", timing="arc") == A
    assert new_motion("Low", "c0", "c2") == B
    rig = bpy.data.objects["Rig"]
    rig.spacetime_sketch.active_motion = 0
    push("active motion")
    assert press("add_layer") == {'FINISHED'}
    assert press("add_layer") == {'FINISHED'}
    draw_on("Stroke", "Over-sketch", 12, segment((0, -3, 3), (0, 0, 4.5)))
    draw_on("Stroke", "Over-sketch", 24, segment((0, 0, 1), (0, 3, 3)))
    draw_on("Stroke", "Over-sketch.001", 24, segment((0, 0, 3.5), (0, 3.5, 2)))
    draw_on("Stroke", "Over-sketch.001", 32, segment((0, 2, 0), (0, 5, 1.5)))
    push("Grease Pencil Draw")
    assert press("bake_all") == {'FINISHED'}
    m = rig.spacetime_sketch.motions[A]
    assert [x.name for x in m.layers] == ["Base", "Over-sketch", "Over-sketch.001"]
    assert [[k.frame for k in x.keys] for x in m.layers] == [[], [12, 24], [24, 32]]
    return rig


# --- What there is: the stored stack, the keys, the strokes -------------------------------------------

def rna(struct):
    """Every property of an RNA struct as plain data (IDs by name, collections item by item)."""
    out = {}
    for prop in struct.bl_rna.properties:
        key = prop.identifier
        if key == "rna_type":
            continue
        value = getattr(struct, key)
        if prop.type == 'POINTER':
            out[key] = None if value is None else value.name if isinstance(value, bpy.types.ID) else rna(value)
        elif prop.type == 'COLLECTION':
            out[key] = [rna(item) for item in value]
        elif getattr(prop, "is_array", False):
            out[key] = tuple(value)
        else:
            out[key] = value
    return out


def stack_state():
    """The stored motions of every armature (all of it: names, order, mute flags, settings, keys'
    settings, active items) and the panel's scene fields."""
    return ({obj.name: rna(obj.spacetime_sketch) for obj in bpy.data.objects if obj.type == 'ARMATURE'},
            rna(bpy.context.scene.spacetime_sketch))


def keys_state():
    """Every armature's keys, bit for bit."""
    return {obj.name: {k: v.tobytes() for k, v in U.all_keys(obj).items()}
            for obj in bpy.data.objects if obj.type == 'ARMATURE'}


def strokes_state():
    """Every Grease Pencil object's layers and keyframes, with their points bit for bit."""
    out = {}
    for obj in bpy.data.objects:
        if obj.type != 'GREASEPENCIL':
            continue
        layers = {}
        for layer in obj.data.layers:
            frames = []
            for keyframe in layer.frames:
                drawing = keyframe.drawing
                position = drawing.attributes.get("position")
                flat = np.empty(3 * len(position.data) if position is not None else 0, np.float32)
                if position is not None:
                    position.data.foreach_get("vector", flat)
                frames.append((keyframe.frame_number, len(drawing.strokes), flat.tobytes()))
            layers[layer.name] = frames
        out[obj.name] = (obj.data.layers.active.name if obj.data.layers.active else None, layers)
    return out


def differences(a, b, path=""):
    """Where two plain-data states differ: a list of paths (for the failure messages)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in differences(a.get(k), b.get(k), f"{path}/{k}")]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b):
        return [d for k, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{k}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"[:300]]


def state():
    return {"objects": sorted(obj.name for obj in bpy.data.objects), "stack": stack_state(), "keys": keys_state(),
            "strokes": strokes_state(), "mode": bpy.context.mode}


def assert_same(got, want, what):
    for part in want:
        assert got[part] == want[part], f"{what}: {part} differs: {differences(got[part], want[part])[:5]}"


def one_undo_step(action, what, changes=("stack",)):
    """action() (a press of the panel), then ONE undo restores everything as it was before, and redo
    as it was after. `changes`: the parts the action must change. Returns (before, after)."""
    before = state()
    action()
    after = state()
    for part in changes:
        assert after[part] != before[part], f"{what} changed no {part}"
    undo()
    assert_same(state(), before, f"{what}, undone")
    redo()
    assert_same(state(), after, f"{what}, redone")
    return before, after


def bone_keys(keys, prefix):
    """The keys of the bones named prefix..."""
    return {k: v for k, v in keys.items() if k[0].startswith(f'pose.bones["{prefix}')}


# --- live(): the panel as Blender draws it, screenshots, real input ---------------------------------------

LIVE = {"error": None, "checks": {}}


class _Recorder(G.LayoutRecorder):
    """A UILayout passed through to the real one, recording every property drawn: (owner, name)."""

    def _record(self, name, args, kw):
        if name in ("prop", "prop_search") and args:
            self._seen.append((args[0].as_pointer(), args[1]))


class _Drawn:
    """The panel as Blender draws it: each panel's draw and each list's draw_item wrapped to count the
    calls, keep any exception, and record the properties the panels drew."""

    def __init__(self):
        self.calls, self.errors, self.props, self.items = collections.Counter(), [], collections.defaultdict(list), \
            collections.defaultdict(list)
        self.saved = []

    def install(self):
        for name in PANELS:
            cls = getattr(bpy.types, name)
            self.saved.append((cls, "draw", cls.draw))
            cls.draw = self._panel(name, cls.draw)
        for name in LISTS:
            cls = getattr(bpy.types, name)
            self.saved.append((cls, "draw_item", cls.draw_item))
            cls.draw_item = self._item(name, cls.draw_item)

    def uninstall(self):
        for cls, attr, original in self.saved:
            setattr(cls, attr, original)
        self.saved.clear()

    def reset(self):
        self.calls.clear()
        self.props.clear()
        self.items.clear()

    def _panel(self, name, draw):
        return G.recorded_draw(name, draw, self.calls, self.errors, self.props, _Recorder)

    def _item(self, name, draw_item):
        drawn = self

        # (Blender passes as many arguments as the function names: all of them, by name.)
        def wrapped(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
            drawn.calls[name] += 1
            drawn.items[name].append(item.name)
            try:
                return draw_item(self, context, layout, data, item, icon, active_data, active_property, index,
                                 flt_flag)
            except Exception:
                drawn.errors.append(f"{name}: {traceback.format_exc()}")
                raise
        return wrapped


def changed_rows(a, b):
    """The rows (from the region's top) where the panels in two crops of the sidebar differ (the
    tabs and the scroll bar at its right edge left out)."""
    return np.flatnonzero((a[:, :-40] != b[:, :-40]).any(axis=(1, 2)))


def changed_fraction(a, b):
    return float((a != b).any(axis=2).mean())


def live():
    drawn = _Drawn()
    if os.path.isdir(shots_dir()):  # this run's screenshots only
        for name in os.listdir(shots_dir()):
            os.remove(os.path.join(shots_dir(), name))
    os.makedirs(shots_dir(), exist_ok=True)
    system = bpy.context.preferences.system
    overlap = system.use_region_overlap
    system.use_region_overlap = False  # the sidebar opaque: its pixels are the panel's alone
    try:
        yield from _live(drawn)
    except Exception:
        LIVE["error"] = traceback.format_exc()
        print(LIVE["error"])
    finally:
        drawn.uninstall()
        system.use_region_overlap = overlap


def _live(drawn):
    checks = LIVE["checks"]
    bar = yield from G.open_sidebar()
    _, area, _ = view3d()
    drawn.install()
    yield from park()

    def settle():
        """Waits until the sidebar is drawn as it is now: twice redrawn, each time seen drawn, then
        until it shows the same twice in a row (panels slide into place)."""
        for _ in range(2):
            drawn.reset()
            area.tag_redraw()
            yield from G.until(lambda: drawn.calls["SPACETIME_SKETCH_PT_bake"], "the sidebar drawn again")
        yield from G.steady(bar)

    # 1. No armature.
    build(armature=False)
    yield from settle()
    shot = screenshot("1-no-armature")
    checks["no armature"] = (dict(drawn.calls), list(drawn.errors))
    empty = crop(shot, bar)
    # 2. An armature without motions.
    build()
    yield from settle()
    shot = screenshot("2-armature-without-motions")
    checks["no motions"] = (dict(drawn.calls), list(drawn.errors), dict(drawn.items))
    no_motions = crop(shot, bar)
    # 3. Two motions, several layers.
    stacked()
    yield from settle()
    shot = screenshot("3-two-motions")
    checks["two motions"] = (dict(drawn.calls), list(drawn.errors), {k: list(v) for k, v in drawn.items.items()})
    two = crop(shot, bar)
    checks["crops"] = {"region": (bar.width, bar.height),
                       "distinct colours": {name: len(np.unique(c.reshape(-1, 3), axis=0))
                                            for name, c in (("empty", empty), ("no motions", no_motions),
                                                            ("two motions", two))},
                       "empty vs no motions": changed_fraction(empty, no_motions),
                       "no motions vs two motions": changed_fraction(no_motions, two)}
    yield from _live_rename(drawn, bar, area, settle)
    yield from _live_mute(drawn, bar, area, settle)
    yield from _live_over_sketch(drawn, bar, area, settle)
    yield from _live_settings(drawn, bar, area, settle)


def _find_row(bar, settle, rename, name):
    """Where a list row is drawn: rename its item from Python to a wide name, and see which rows of
    the sidebar change. Returns (y, x) inside the row's name, from the region's top left, and the
    column where the name starts."""
    yield from settle()
    before = crop(screenshot(f"{name}-to-locate"), bar)
    old = rename("WWWWWWWWWW")
    yield from settle()
    after = crop(screenshot(f"{name}-located"), bar)
    rename(old)
    rows = changed_rows(before, after)
    assert len(rows), f"renaming {name} changed nothing in the sidebar"
    columns = np.flatnonzero((before[rows] != after[rows]).any(axis=(0, 2)))
    LIVE["checks"][f"{name} row"] = (int(rows[0]), int(rows[-1]), int(columns[0]), int(columns[-1]))
    yield from settle()  # drawn with its own name again
    return (rows[0] + rows[-1]) // 2, columns[0] + 0.5 * (columns[-1] - columns[0]), columns[0]


def _live_rename(drawn, bar, area, settle):
    """A layer and a motion renamed by a real double-click in their list, typing, Return; then a
    real Ctrl+Z takes the rename back (one step), Ctrl+Shift+Z brings it again."""
    checks = LIVE["checks"]
    height = bpy.context.window_manager.windows[0].height
    for what, get, activate in (
            ("layer", lambda: bpy.data.objects["Rig"].spacetime_sketch.motions[A].layers[1],
             lambda: setattr(bpy.data.objects["Rig"].spacetime_sketch.motions[A], "active_layer", 1)),
            ("motion", lambda: bpy.data.objects["Rig"].spacetime_sketch.motions[1],
             lambda: setattr(bpy.data.objects["Rig"].spacetime_sketch, "active_motion", 1))):
        def rename(name, get=get):
            item = get()
            old, item.name = item.name, name
            return old

        old = get().name
        # The row made active first (a click on another row activates it: a step of its own).
        activate()
        push("active row")
        y, x, _ = yield from _find_row(bar, settle, rename, what)
        sx, sy = to_screen(bar, x, y, height)
        stack_before, keys_before = stack_state(), keys_state()
        yield from click(sx, sy, "--repeat", "2", "--delay", "60", "1")
        new = f"Renamed {what}"
        yield from G.key("ctrl+a")  # all of the old name, whatever the double-click selected
        yield from xdotool("type", "--delay", "20", new)
        yield from G.redrawn()
        yield from G.key("Return", done=lambda get=get, new=new: get().name == new, what=f"the {what} renamed", must=False)
        screenshot(f"4-{what}-renamed")
        renamed = get().name
        stack_renamed = stack_state()
        # Ctrl+Z, with the pointer over the 3D view.
        yield from park()
        yield from G.redrawn()
        yield from G.undo()
        undone = get().name
        stack_undone, keys_undone = stack_state(), keys_state()
        yield from G.undo("ctrl+shift+z")
        checks[f"{what} rename"] = {"old": old, "typed": new, "renamed": renamed, "undone": undone,
                                    "redone": get().name,
                                    "undo leaves": differences(stack_undone, stack_before),
                                    "undo keeps the keys": keys_undone == keys_before,
                                    "redo": stack_state() == stack_renamed}
    checks["rename errors"] = list(drawn.errors)


def _live_mute(drawn, bar, area, settle):
    """The mute icon of a layer's row clicked for real: the layer is muted and the motion baked again;
    a real Ctrl+Z takes both back (one step), Ctrl+Shift+Z brings them again."""
    checks = LIVE["checks"]
    height = bpy.context.window_manager.windows[0].height

    def layer():
        return bpy.data.objects["Rig"].spacetime_sketch.motions[A].layers[2]

    def rename(name):
        old, layer().name = layer().name, name
        return old

    bpy.data.objects["Rig"].spacetime_sketch.active_motion = 0
    bpy.data.objects["Rig"].spacetime_sketch.motions[A].active_layer = 2
    push("active row")
    y, _, left = yield from _find_row(bar, settle, rename, "muted layer")
    before = {"stack": stack_state(), "keys": keys_state()}
    sx, sy = to_screen(bar, left - 18, y, height)  # the eye, left of the name
    yield from click(sx, sy)
    yield from G.until(lambda: layer().mute, "the layer muted", must=False)
    yield from G.settled()
    yield from park()
    yield from settle()
    screenshot("5-layer-muted")
    muted = {"stack": stack_state(), "keys": keys_state(), "mute": layer().mute}
    yield from G.undo()
    undone = {"stack": stack_state(), "keys": keys_state(), "mute": layer().mute}
    yield from G.undo("ctrl+shift+z")
    checks["mute click"] = {"muted": muted["mute"], "keys changed": muted["keys"] != before["keys"],
                            "undone": undone["mute"], "undo leaves": differences(undone["stack"], before["stack"]),
                            "undo restores the keys": undone["keys"] == before["keys"],
                            "redone": layer().mute, "redo restores the keys": keys_state() == muted["keys"],
                            "errors": list(drawn.errors)}


def _header(bar, settle, name):
    """gui_util.sub_panel_header, its line kept in the checks (the headers below are placed from it)."""
    top, bottom = yield from G.sub_panel_header(bar, settle, name)
    LIVE["checks"][f"{name} header"] = (top, bottom)
    return top, bottom


def _click_header(bar, settle, name):
    """A real click on a sub-panel's header: it opens (or closes)."""
    height = bpy.context.window_manager.windows[0].height
    top, bottom = yield from _header(bar, settle, name)
    x, y = to_screen(bar, bar.width // 2, (top + bottom) // 2, height)
    yield from click(x, y)
    yield from park()
    yield from settle()


def _live_settings(drawn, bar, area, settle):
    """Layers and Settings (open at first) closed by real clicks on their headers, then the closed
    sub-panels (Copy To, New Motion, Settings) opened the same way, then the active motion switched:
    what Settings draws follows, in its properties' owner and on screen."""
    checks = LIVE["checks"]
    rig = bpy.data.objects["Rig"]
    motions = rig.spacetime_sketch.motions
    rig.spacetime_sketch.active_motion = 0
    for m in motions:
        m.active_layer = 0  # the base: a short Layers sub-panel
    yield from _click_header(bar, settle, "SPACETIME_SKETCH_PT_layers")
    checks["layers closed"] = drawn.calls["SPACETIME_SKETCH_PT_layers"]
    yield from _click_header(bar, settle, "SPACETIME_SKETCH_PT_settings")  # (room for the headers below it)
    checks["settings closed"] = drawn.calls["SPACETIME_SKETCH_PT_settings"]
    for name in ("SPACETIME_SKETCH_PT_copy", "SPACETIME_SKETCH_PT_new", "SPACETIME_SKETCH_PT_settings"):
        yield from settle()
        assert drawn.calls[name] == 0, f"{name}, closed, was drawn"
        yield from _click_header(bar, settle, name)
        checks[f"{name} opened"] = (drawn.calls[name], list(drawn.errors))
    seen = {}
    for index in (0, 1):
        rig.spacetime_sketch.active_motion = index
        yield from settle()
        shot = crop(screenshot(f"6-settings-of-{motions[index].name}"), bar)
        props = drawn.props["SPACETIME_SKETCH_PT_settings"]
        seen[index] = {"draws": drawn.calls["SPACETIME_SKETCH_PT_settings"],
                       "owners": sorted({p for p, _ in props}), "names": [n for _, n in props],
                       "motion": motions[index].as_pointer(), "timing": motions[index].timing, "crop": shot}
    checks["settings"] = {k: {n: v for n, v in s.items() if n != "crop"} for k, s in seen.items()}
    # Below the Layers header (closed) and the Settings header under it: the settings themselves.
    below = checks["SPACETIME_SKETCH_PT_layers header"][1] + 40
    checks["settings rows changed"] = [int(r) for r in changed_rows(seen[0]["crop"], seen[1]["crop"]) if r > below]
    checks["settings errors"] = list(drawn.errors)
    rig.spacetime_sketch.active_motion = 0


def _live_over_sketch(drawn, bar, area, settle):
    """Over-sketch at frame 20 (the panel's button): Grease Pencil draw mode, the panel still showing
    the armature's motions; a stroke there and Bake: the over-sketch layer lists its key."""
    rig = bpy.data.objects["Rig"]
    rig.spacetime_sketch.active_motion = 1  # (the renamed one: no over-sketch layer yet)
    bpy.context.scene.frame_set(20)
    push("frame")
    assert press("draw_key") == {'FINISHED'}
    yield from settle()
    drawing = crop(screenshot("7-over-sketch-in-draw-mode"), bar)
    LIVE["checks"]["draw mode"] = {"mode": bpy.context.mode, "calls": dict(drawn.calls), "errors": list(drawn.errors),
                                   "layers": list(drawn.items["SPACETIME_SKETCH_UL_layers"])}
    draw_on("Low", "Over-sketch", 20, segment((0, -1, -1), (0, 2, -0.5)))
    push("Grease Pencil Draw")
    assert press("bake") == {'FINISHED'}
    yield from settle()
    baked = crop(screenshot("8-over-sketch-baked"), bar)
    layer = bpy.data.objects["Rig"].spacetime_sketch.motions[1].layers[1]
    LIVE["checks"]["over-sketch baked"] = {"keys": [k.frame for k in layer.keys], "errors": list(drawn.errors),
                                           "rows changed": len(changed_rows(drawing, baked))}
    with in_view():  # back to the armature, in object mode (draw mode's asset shelf shortens the sidebar)
        bpy.ops.object.mode_set(mode='OBJECT')
        rig = bpy.data.objects["Rig"]
        bpy.context.view_layer.objects.active = rig
        rig.select_set(True)
    push("object mode")


# --- The tests: what live() saw ----------------------------------------------------------------------

def live_checks():
    return G.checks(LIVE)


def test_the_lists_and_sub_panels_are_registered():
    for name in PANELS + LISTS:
        assert hasattr(bpy.types, name), name
    for name in PANELS:
        cls = getattr(bpy.types, name)
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ('VIEW_3D', 'UI', "Space-Time")
        parent = "SPACETIME_SKETCH_PT_settings" if name == "SPACETIME_SKETCH_PT_more_settings" else PANELS[0]
        assert name == PANELS[0] or cls.bl_parent_id == parent, name
    # The rarely used settings: closed at first.
    assert bpy.types.SPACETIME_SKETCH_PT_more_settings.bl_options == {'DEFAULT_CLOSED'}
    assert issubclass(bpy.types.SPACETIME_SKETCH_UL_motions, bpy.types.UIList)
    assert issubclass(bpy.types.SPACETIME_SKETCH_UL_layers, bpy.types.UIList)


def test_the_panel_draws_with_no_armature():
    calls, errors = live_checks()["no armature"]
    assert not errors, errors
    assert calls.get("SPACETIME_SKETCH_PT_bake", 0) > 0
    # Nothing of a motion's: its sub-panels are not drawn, and there are no lists to fill.
    assert not any(calls.get(name) for name in PANELS[1:] + LISTS), calls


def test_the_panel_draws_an_armature_without_motions():
    calls, errors, items = live_checks()["no motions"]
    assert not errors, errors
    assert calls.get("SPACETIME_SKETCH_PT_bake", 0) > 0
    assert not any(calls.get(name) for name in PANELS[1:]), calls
    assert not items.get("SPACETIME_SKETCH_UL_motions")


def test_the_panel_draws_two_motions_and_their_layers():
    calls, errors, items = live_checks()["two motions"]
    assert not errors, errors
    for name in ("SPACETIME_SKETCH_PT_bake", "SPACETIME_SKETCH_PT_layers", "SPACETIME_SKETCH_PT_settings"):
        assert calls.get(name, 0) > 0, name
    for name in ("SPACETIME_SKETCH_PT_more_settings", "SPACETIME_SKETCH_PT_new", "SPACETIME_SKETCH_PT_copy"):
        assert calls.get(name, 0) == 0, name  # closed at first: not drawn (opened below)
    assert set(items["SPACETIME_SKETCH_UL_motions"]) == {A, B}
    assert set(items["SPACETIME_SKETCH_UL_layers"]) == {"Base", "Over-sketch", "Over-sketch.001"}


def test_the_screenshots_show_the_sidebar_and_its_changes():
    crops = live_checks()["crops"]
    width, height = crops["region"]
    assert width > 100 and height > 300, crops
    for name, colours in crops["distinct colours"].items():
        assert colours > 20, f"the sidebar looks blank ({name}): {colours} colours"
    assert crops["empty vs no motions"] > 0.002, crops
    assert crops["no motions vs two motions"] > 0.02, crops
    for path in G.SHOTS.values():
        assert os.path.getsize(path) > 10000, path


@pytest.mark.parametrize("what", ["layer", "motion"])
def test_a_real_double_click_renames_and_ctrl_z_takes_it_back(what):
    checks = live_checks()
    assert not checks["rename errors"], checks["rename errors"]
    r = checks[f"{what} rename"]
    assert r["renamed"] == r["typed"], r
    assert r["undone"] == r["old"] and not r["undo leaves"] and r["undo keeps the keys"], r
    assert r["redone"] == r["typed"] and r["redo"], r


def test_a_real_click_on_the_mute_icon_mutes_and_ctrl_z_takes_it_back():
    r = live_checks()["mute click"]
    assert not r["errors"], r["errors"]
    assert r["muted"] and r["keys changed"], r  # muted, and baked again without it
    assert not r["undone"] and not r["undo leaves"] and r["undo restores the keys"], r
    assert r["redone"] and r["redo restores the keys"], r


def test_the_panel_in_grease_pencil_draw_mode():
    checks = live_checks()
    d = checks["draw mode"]
    assert d["mode"] == 'PAINT_GREASE_PENCIL' and not d["errors"], d
    # The armature is not the active object any more: the panel shows it still, and its motion's layers.
    assert d["calls"].get("SPACETIME_SKETCH_PT_layers", 0) > 0 and d["layers"][-2:] == ["Base", "Over-sketch"], d
    b = checks["over-sketch baked"]
    assert b["keys"] == [20] and not b["errors"] and b["rows changed"] > 0, b  # "0 keys" became "1 key"


def test_the_closed_sub_panels_open_and_draw():
    checks = live_checks()
    for name in ("SPACETIME_SKETCH_PT_copy", "SPACETIME_SKETCH_PT_new", "SPACETIME_SKETCH_PT_settings"):
        calls, errors = checks[f"{name} opened"]
        assert calls > 0 and not errors, (name, calls, errors)
    assert checks["layers closed"] == 0  # and Layers, closed by a click, is no longer drawn
    assert checks["settings closed"] == 0


def test_the_settings_shown_are_the_active_motions():
    checks = live_checks()
    assert not checks["settings errors"], checks["settings errors"]
    seen = checks["settings"]
    for index in (0, 1):
        s = seen[index]
        assert s["draws"] > 0, "the Settings sub-panel did not open"
        assert s["owners"] == [s["motion"]], s  # every property drawn is the active motion's
        assert {"timing", "behavior", "stretch", "keys", "range_mode", "inherit_stretch"} <= set(s["names"])
    assert seen[0]["timing"] == "arc" and seen[1]["timing"] == "pen"
    assert checks["settings rows changed"], "switching the active motion changed nothing in the Settings sub-panel"


# --- The tests: each button, one undo step ---------------------------------------------------------

def test_settings_follow_the_active_motion_in_a_recorded_draw():
    rig = stacked()
    seen = []

    class Layout:
        def __getattr__(self, name):
            def call(*args, **kw):
                if name in ("prop", "prop_search") and args:
                    seen.append((args[0], args[1]))
                return Layout()
            return call

    class Panel:
        layout = Layout()

    for index in (0, 1, 0):
        rig.spacetime_sketch.active_motion = index
        seen.clear()
        with in_view():
            assert ui.active_motion(bpy.context)[1] == rig.spacetime_sketch.motions[index]
            bpy.types.SPACETIME_SKETCH_PT_settings.draw(Panel(), bpy.context)
        motion = rig.spacetime_sketch.motions[index]
        assert seen and all(owner == motion for owner, _ in seen)
        assert ("timing", motion.timing) in [(n, getattr(o, n)) for o, n in seen]


def test_new_motion_and_remove_motion():
    rig = stacked()
    s = bpy.context.scene.spacetime_sketch
    s.stroke, s.from_bone, s.to_bone = bpy.data.objects["Low"], "c1", "c2"
    push("draft")
    before, after = one_undo_step(lambda: press("new_motion"), "New Motion")
    rig = bpy.data.objects["Rig"]
    assert [m.name for m in rig.spacetime_sketch.motions] == [A, B, "c1-c2"]
    assert rig.spacetime_sketch.active_motion == 2
    assert after["keys"] == before["keys"]  # only stored: not baked
    rig.spacetime_sketch.active_motion = 1
    push("active motion")
    before, after = one_undo_step(lambda: press("remove_motion"), "Remove Motion")
    rig = bpy.data.objects["Rig"]
    assert [m.name for m in rig.spacetime_sketch.motions] == [A, "c1-c2"]
    assert after["keys"] == before["keys"]  # its keys stay


def test_bake_bakes_the_active_motion_and_bake_all_every_one():
    rig = stacked()
    motions = rig.spacetime_sketch.motions
    motions[A].timing, motions[B].timing = "index", "arc"  # both edited, neither baked yet
    rig.spacetime_sketch.active_motion = 1
    push("settings")
    before, after = one_undo_step(lambda: press("bake"), "Bake", changes=("keys",))
    old, new = before["keys"]["Rig"], after["keys"]["Rig"]
    assert bone_keys(new, "b") == bone_keys(old, "b")  # the other motion's keys untouched
    assert bone_keys(new, "c") != bone_keys(old, "c") and bone_keys(new, "c")
    assert after["keys"]["Other"] == before["keys"]["Other"]
    before, after = one_undo_step(lambda: press("bake_all"), "Bake All", changes=("keys",))
    old, new = before["keys"]["Rig"], after["keys"]["Rig"]
    assert bone_keys(new, "b") != bone_keys(old, "b")
    assert bone_keys(new, "c") == bone_keys(old, "c")  # baked again, from the same: bit for bit


def test_add_remove_and_move_layers():
    stacked()
    before, after = one_undo_step(lambda: press("add_layer"), "Add Layer", changes=("stack", "strokes"))
    layers = bpy.data.objects["Rig"].spacetime_sketch.motions[A].layers
    assert [x.name for x in layers] == ["Base", "Over-sketch", "Over-sketch.001", "Over-sketch.002"]
    assert "Over-sketch.002" in after["strokes"]["Stroke"][1]  # its Grease Pencil layer made
    # Move: the two layers' keys at frame 24 swap which wins.
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    motion.active_layer = 1
    push("active layer")
    one_undo_step(lambda: press("move_layer", direction="up"), "Move Layer Up", changes=("stack", "keys"))
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    assert [x.name for x in motion.layers] == ["Base", "Over-sketch.001", "Over-sketch", "Over-sketch.002"]
    assert motion.active_layer == 2
    one_undo_step(lambda: press("move_layer", direction="down"), "Move Layer Down", changes=("stack", "keys"))
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    assert [x.name for x in motion.layers] == ["Base", "Over-sketch", "Over-sketch.001", "Over-sketch.002"]
    # Remove: the layer with keys goes, the motion is baked without it.
    motion.active_layer = 2
    push("active layer")
    before, after = one_undo_step(lambda: press("remove_layer"), "Remove Layer", changes=("stack", "keys"))
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    assert [x.name for x in motion.layers] == ["Base", "Over-sketch", "Over-sketch.002"]
    assert after["strokes"] == before["strokes"]  # its strokes stay


def test_a_muted_layer_does_not_apply():
    stacked()
    unmuted = keys_state()["Rig"]
    _, muted = one_undo_step(lambda: press("mute_layer", index=2), "Mute Layer", changes=("stack", "keys"))
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    assert [x.mute for x in motion.layers] == [False, False, True]
    _, back = one_undo_step(lambda: press("mute_layer", index=2), "Unmute Layer", changes=("stack", "keys"))
    assert back["keys"]["Rig"] == unmuted  # unmuted: as before, bit for bit
    # Muted, the keys are those of the motion without the layer, bit for bit.
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
    motion.active_layer = 2
    push("active layer")
    assert press("remove_layer") == {'FINISHED'}
    assert [x.name for x in bpy.data.objects["Rig"].spacetime_sketch.motions[A].layers] == ["Base", "Over-sketch"]
    assert keys_state()["Rig"] == muted["keys"]["Rig"]


@pytest.mark.parametrize("what", ["layer", "motion"])
def test_rename_is_one_undo_step(what):
    stacked()

    def rename():
        # What the list's double-click does: the RNA name set, and one undo step pushed by the UI.
        motion = bpy.data.objects["Rig"].spacetime_sketch.motions[A]
        item = motion.layers[1] if what == "layer" else motion
        item.name = "Renamed"
        push("Name")

    one_undo_step(rename, f"Rename {what}")
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[0]
    assert (motion.layers[1].name if what == "layer" else motion.name) == "Renamed"
    # The renamed stack still bakes, to the same keys.
    keys = keys_state()["Rig"]
    assert press("bake") == {'FINISHED'}
    assert keys_state()["Rig"] == keys


def test_copy_to():
    stacked()
    s = bpy.context.scene.spacetime_sketch
    s.copy_armature, s.copy_from, s.copy_to = bpy.data.objects["Other"], "d0", "d2"
    push("Copy To fields")
    before, after = one_undo_step(lambda: press("copy_motion"), "Copy To", changes=("stack", "keys", "objects"))
    other = bpy.data.objects["Other"]
    (copy,) = other.spacetime_sketch.motions
    assert copy.name == "d0-d2" and [x.name for x in copy.layers] == ["Base", "Over-sketch", "Over-sketch.001"]
    assert after["keys"]["Rig"] == before["keys"]["Rig"] and after["keys"]["Other"]
    assert "Stroke (d0-d2)" in after["objects"]


def test_over_sketching_in_the_gui():
    rig = stacked()
    rig.spacetime_sketch.active_motion = 1  # B: no over-sketch layer yet
    bpy.context.scene.frame_set(20)
    push("frame")
    before, after = one_undo_step(lambda: press("draw_key"), "Over-sketch Key", changes=("stack", "strokes", "mode"))
    gp = bpy.data.objects["Low"]
    assert bpy.context.mode == 'PAINT_GREASE_PENCIL' and gp.mode == 'PAINT_GREASE_PENCIL'
    assert bpy.context.view_layer.objects.active == gp
    assert gp.data.layers.active.name == "Over-sketch"
    assert [f.frame_number for f in gp.data.layers["Over-sketch"].frames] == [20]
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[B]
    assert [(x.name, x.kind) for x in motion.layers] == [("Base", "base"), ("Over-sketch", "oversketch")]
    assert motion.active_layer == 1 and not len(motion.layers[1].keys)
    # The stroke drawn there (as a pen stroke leaves it: its own undo step), then Bake: a key.
    draw_on("Low", "Over-sketch", 20, segment((0, -1, -1), (0, 2, -0.5)))
    push("Grease Pencil Draw")
    before, after = one_undo_step(lambda: press("bake"), "Bake the over-sketch", changes=("stack", "keys"))
    motion = bpy.data.objects["Rig"].spacetime_sketch.motions[B]
    assert [k.frame for k in motion.layers[1].keys] == [20]
    assert bone_keys(after["keys"]["Rig"], "b") == bone_keys(before["keys"]["Rig"], "b")
    assert bpy.context.mode == 'PAINT_GREASE_PENCIL'
    assert after["strokes"] == before["strokes"]


def test_keep_the_screenshots():
    """Not a check: the screenshots stay in the test's tmp dir (listed here)."""
    for path in G.SHOTS.values():
        assert os.path.isfile(path)
    print("screenshots:", *sorted(G.SHOTS.values()), sep="\n  ")
    print("live checks:", *(f"{k}: {v}" for k, v in LIVE["checks"].items()), sep="\n  ")
