# SPDX-License-Identifier: GPL-3.0-or-later
"""Quick Start's body line (issue 20, point 1), as plain data (no bpy): what the animator chose,
else the line an animator means.

- Two selected bones: the line between them. One: the longest chain (by length, among shown bones)
  down from it. A hidden or unselected active bone is no choice; neither is every shown bone
  selected (a metarig as Rigify adds it).
- Otherwise, on a Rigify metarig (bones carrying Rigify's rig types): the spine, from the tail's tip
  (the hips where there is no tail) to the head, found by the rig types (spines.basic_spine, the
  spines.basic_tail hanging from it, the spines.super_head above it).
- On a rig Rigify generated (its ORG- bones keep the metarig's rig types): the torso's spine, the
  longest line of its controls a space-time curve can drive (a tail or a neck there turns about its
  held base: key lines only), when the caller's `drivable` says the bake takes it.
- Otherwise the longest chain by length among the shown bones.

bones: {name: Bone}, every bone of the armature.
"""

from dataclasses import dataclass
from typing import Optional

from .errors import BakeError

SPINE, TAIL, HEAD = "spines.basic_spine", "spines.basic_tail", "spines.super_head"
ANOTHER = "to pick another line, select its two end bones in pose mode and press Quick Start again"


@dataclass(frozen=True)
class Bone:
    parent: Optional[str] = None
    length: float = 1.0
    shown: bool = True          # pose mode shows it (not hidden, on a visible collection or on none)
    connected: bool = False     # its head joined to its parent's tail
    rigify_type: str = ""


@dataclass(frozen=True)
class Pick:
    first: str
    last: str
    why: str                    # how the line was picked, in the user's words
    chosen: bool = False        # picked by the selection (else Quick Start's own pick: say how to change it)

    def phrase(self):
        line = (f"body line {self.first} to {self.last}" if self.first != self.last
                else f"body line {self.first} (one bone)")
        return f"{line} ({self.why})" if self.chosen else f"{line} ({self.why}; {ANOTHER})"


def _children(bones):
    children = {name: [] for name in bones}
    for name in sorted(bones):
        parent = bones[name].parent
        if parent is not None and parent in children:
            children[parent].append(name)
    return children


def rigify_parts(bones):
    """{rig type: [chains]}: each bone carrying a type, followed along its single connected child
    while that child carries no type of its own (how Rigify's chain rigs take their bones)."""
    children = _children(bones)
    parts = {}
    for name in sorted(bones):
        kind = bones[name].rigify_type
        if not kind:
            continue
        chain = [name]
        while True:
            kids = [c for c in children[chain[-1]] if bones[c].connected]
            if len(kids) != 1 or bones[kids[0]].rigify_type:
                break
            chain.append(kids[0])
        parts.setdefault(kind, []).append(chain)
    return parts


def _ancestors(bones, name):
    out, parent = [], bones[name].parent
    while parent is not None and parent in bones:
        out.append(parent)
        parent = bones[parent].parent
    return out


def _chain_length(bones, chain):
    return sum(bones[b].length for b in chain)


def _between(bones, first, last):
    """The bones of the line first..last (through their common ancestor), or None without one."""
    up_first, up_last = [first] + _ancestors(bones, first), [last] + _ancestors(bones, last)
    common = next((b for b in up_first if b in up_last), None)
    if common is None:
        return None
    return up_first[:up_first.index(common) + 1] + up_last[:up_last.index(common)][::-1]


def _spine_parts(parts, bones):
    """(spine, tail, head) chains of the body: the longest spines.basic_spine chain; the longest
    spines.basic_tail chain hanging from it; the longest spines.super_head chain above it. None when
    there is no spine; tail and head None when missing."""
    spines = parts.get(SPINE)
    if not spines:
        return None
    spine = max(sorted(spines), key=lambda c: _chain_length(bones, c))
    on_spine = set(spine)
    tails = [c for c in parts.get(TAIL, ()) if on_spine & set(_ancestors(bones, c[0]))]
    heads = [c for c in parts.get(HEAD, ()) if on_spine & set(_ancestors(bones, c[0]))]
    tail = max(sorted(tails), key=lambda c: _chain_length(bones, c)) if tails else None
    head = max(sorted(heads), key=lambda c: _chain_length(bones, c)) if heads else None
    return spine, tail, head


def metarig_spine(bones):
    """A metarig's spine: (first, last, why), from the tail's tip (else the hips) to the head (else
    the spine's top), every bone of the line shown; None when the armature is no metarig or its
    spine is hidden."""
    typed = {n: b for n, b in bones.items() if b.rigify_type and not n.startswith("ORG-")}
    if not typed:
        return None
    found = _spine_parts(rigify_parts({n: b for n, b in bones.items() if not n.startswith("ORG-")}), bones)
    if found is None:
        return None
    spine, tail, head = found
    options = []
    for start, start_words in ((tail, "the tail's tip"), (spine, "the hips")):
        for end, end_words in ((head, "the head"), (spine, "the spine's top")):
            if start is None or end is None:
                continue
            first, last = (start[-1] if start is tail else start[0]), end[-1]
            options.append((first, last, f"the metarig's spine, from {start_words} to {end_words}"))
    for first, last, why in options:
        line = _between(bones, first, last)
        if line is not None and all(bones[b].shown for b in line):
            return first, last, why
    return None


def generated_spine(bones):
    """A generated Rigify rig's torso spine as its deform bones: (DEF- first, DEF- last); None
    without one. The ORG- bone carrying spines.basic_spine names its first DEF- twin; the DEF- chain
    goes on through single connected DEF- children (a generated rig's ORG- bones are not connected:
    each hangs from its tweak) until the next one's ORG- twin carries a type of its own (the head's)."""
    starts = sorted(n for n, b in bones.items() if n.startswith("ORG-") and b.rigify_type == SPINE
                    and "DEF-" + n[4:] in bones)
    if not starts:
        return None
    children = _children(bones)

    def deform_chain(name):
        out = [name]
        while True:
            kids = [c for c in children[out[-1]] if c.startswith("DEF-") and bones[c].connected]
            if len(kids) != 1 or (bones.get("ORG-" + kids[0][4:]) or Bone()).rigify_type:
                return out
            out.append(kids[0])
    spine = max((deform_chain("DEF-" + n[4:]) for n in starts), key=lambda c: _chain_length(bones, c))
    return (spine[0], spine[-1]) if len(spine) > 1 else None


def longest_by_length(bones, start=None):
    """The longest chain by length among the shown bones: (first, last), from a shown bone with no
    shown parent (or from `start`) down to a leaf, following at each bone the child with the most
    length below it (ties broken by name). A shown bone under a hidden one starts a chain of its own.
    BakeError when no bone is shown."""
    shown = {n for n, b in bones.items() if b.shown}
    if not shown:
        raise BakeError("every bone of the armature is hidden: show the bones of the body line first")
    children = {n: [] for n in shown}
    for name in sorted(shown):
        parent = bones[name].parent
        if parent in shown:
            children[parent].append(name)
    below = {}

    def length_below(name):  # the longest length down from `name`, itself included (no recursion)
        stack = [name]
        while stack:
            top = stack[-1]
            pending = [c for c in children[top] if c not in below]
            if pending:
                stack.extend(pending)
                continue
            below[top] = bones[top].length + max((below[c] for c in children[top]), default=0.0)
            stack.pop()
        return below[name]

    roots = [start] if start is not None else sorted(n for n in shown if bones[n].parent not in shown)
    first = max(roots, key=length_below)  # (max keeps the first of equals: by name)
    last = first
    while children[last]:
        last = max(children[last], key=length_below)
    return first, last


def between_selected(bones, a, b, active=None):
    """(From, To) between two selected bones: the ancestor first when one is above the other, else
    the active one is To (it is the one picked last)."""
    if a in _ancestors(bones, b):
        return a, b
    if b in _ancestors(bones, a):
        return b, a
    return (b, a) if active == a else (a, b)


def pick(bones, selected=(), active=None, drivable=None):
    """Quick Start's body line: a Pick.

    selected: the selected shown bones' names; active: the active bone's name (counted only when
    it is shown and selected); drivable(first, last): on a generated rig, the names the bake takes
    the spine by (e.g. its controls), or None when a space-time curve cannot drive it."""
    if not bones:
        raise BakeError("the armature has no bones")
    selected = [n for n in selected if n in bones and bones[n].shown]
    shown = [n for n in bones if bones[n].shown]
    if len(selected) > 2 and len(selected) == len(shown):
        selected = []  # every bone selected (a metarig as added, or Select All): no choice
    active = active if active in selected else None
    if len(selected) == 2:
        first, last = between_selected(bones, selected[0], selected[1], active)
        if _between(bones, first, last) is None:
            raise BakeError(f"bones {first!r} and {last!r} have no common ancestor (they are in separate trees): "
                            "select two bones connected through a parent")
        return Pick(first, last, "the two selected bones", chosen=True)
    if len(selected) > 2:
        raise BakeError(f"select two bones for the body line's ends, or one to start the longest chain from, or "
                        f"none for Quick Start to pick the spine ({len(selected)} are selected)")
    if len(selected) == 1:
        first, last = longest_by_length(bones, selected[0])
        return Pick(first, last, f"the longest chain down from the selected bone {selected[0]}", chosen=True)
    generated = generated_spine(bones)
    if generated is not None and drivable is not None:
        names = drivable(*generated)
        if names is not None:
            return Pick(names[0], names[1], "the torso's spine, the longest line of this Rigify rig's controls a "
                        "space-time curve can drive")
    metarig = metarig_spine(bones)
    if metarig is not None:
        return Pick(*metarig)
    first, last = longest_by_length(bones)
    length = _chain_length(bones, _between(bones, first, last))
    return Pick(first, last, f"the longest chain of shown bones, {length:.3g} long")
