# SPDX-License-Identifier: GPL-3.0-or-later
"""Bone chains and frame ranges, as plain data (no bpy): parsed, resolved and checked."""

from .errors import BakeError


def parse_chain(text):
    """'FROM:TO' -> (from_bone, to_bone). Bone names may hold any character but ':' separates them."""
    from_bone, sep, to_bone = text.partition(":")
    if not sep or not from_bone or not to_bone or ":" in to_bone:
        raise BakeError(f"--chain takes FROM_BONE:TO_BONE, got {text!r}")
    return from_bone, to_bone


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


def resolve_body_line(parents, first, last, armature_name="the armature"):
    """The bones of the body line from bone `first` to bone `last`, and their common ancestor.

    parents: {bone name: parent name or None} for every bone of the armature.
    Returns (names, common): the bones in line order (first .. common ancestor .. last) and the
    index of the common ancestor among them. When one end is an ancestor of the other the line is a
    plain chain (common is 0, or the last index when `first` lies below `last`).
    Raises BakeError when a bone is missing or the two have no common ancestor.
    """
    for name in (first, last):
        if name not in parents:
            raise BakeError(f"{armature_name} has no bone named {name!r}")

    def up(name):  # name, its parent, ..., the root of its tree
        path = [name]
        while parents[path[-1]] is not None:
            path.append(parents[path[-1]])
        return path

    from_first, from_last = up(first), up(last)
    on_last = set(from_last)
    common = next((b for b in from_first if b in on_last), None)
    if common is None:
        raise BakeError(f"bones {first!r} and {last!r} of {armature_name} have no common ancestor (they are in "
                        f"separate trees, under {from_first[-1]!r} and {from_last[-1]!r}): pick two bones "
                        "connected through a parent")
    side_a = from_first[:from_first.index(common)]
    side_b = from_last[:from_last.index(common)]
    return side_a + [common] + side_b[::-1], len(side_a)
