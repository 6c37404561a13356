# SPDX-License-Identifier: GPL-3.0-or-later
"""Bone chains and frame ranges, as plain data (no bpy): parsed, resolved and checked."""

from .errors import BakeError


def parse_chain(text):
    """'ROOT:TIP' -> (root, tip). Bone names may hold any character but ':' separates them."""
    root, sep, tip = text.partition(":")
    if not sep or not root or not tip or ":" in tip:
        raise BakeError(f"--chain takes ROOT_BONE:TIP_BONE, got {text!r}")
    return root, tip


def parse_frames(text):
    """'START:END' -> (start, end), integers with start < end."""
    start, sep, end = text.partition(":")
    try:
        if not sep:
            raise ValueError
        first, last = int(start), int(end)
    except ValueError:
        raise BakeError(f"--frames takes START:END (whole frame numbers), got {text!r}") from None
    check_frames(first, last)
    return first, last


def check_frames(first, last, scene_range=None):
    """A bake's frames: increasing and, given the scene's (start, end), inside it."""
    if last <= first:
        raise BakeError(f"the frame range {first}-{last} is empty or reversed: the end must come after the start")
    if scene_range is not None:
        start, end = scene_range
        if first < start or last > end:
            raise BakeError(f"the frame range {first}-{last} goes outside the scene's frames {start}-{end}: "
                            "bake inside them, or widen the scene's frame range")


def resolve_chain(parents, root, tip, armature_name="the armature"):
    """The bones from root to tip, root first.

    parents: {bone name: parent name or None} for every bone of the armature.
    Raises BakeError when a bone is missing or the tip does not lie below the root.
    """
    for name in (root, tip):
        if name not in parents:
            raise BakeError(f"{armature_name} has no bone named {name!r}")
    path = [tip]
    while path[-1] != root:
        parent = parents[path[-1]]
        if parent is None:
            raise BakeError(f"bone {tip!r} is not below bone {root!r} in {armature_name}: "
                            "the tip must be a descendant of the root")
        path.append(parent)
    return path[::-1]
