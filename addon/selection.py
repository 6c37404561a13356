# SPDX-License-Identifier: GPL-3.0-or-later
"""The body line from what is selected in pose mode, without an operator: one bone (a one-segment
line) or two bones of one armature.

Pose mode can hold several armatures at once, so two selected bones may belong to different ones.
"""

from .errors import BakeError


def chain_from_selection(context):
    """(armature object name, From bone name, To bone name) from the selected pose bones.

    One bone: the line is that bone alone. Two: the From bone is the ancestor when one bone is above
    the other; otherwise the active bone is To (it is the one picked last). Raises BakeError unless
    one or two bones of one armature are selected.
    """
    bones = list(getattr(context, "selected_pose_bones", None) or [])
    if len(bones) == 1:
        return bones[0].id_data.name, bones[0].name, bones[0].name
    if len(bones) != 2:
        count = len(bones)
        where = " (in pose mode)" if count == 0 else ""
        raise BakeError(f"select one bone or two bones{where}, {count} are selected")
    return (bones[0].id_data.name,) + line_between(bones[0], bones[1], getattr(context, "active_pose_bone", None))


def line_between(a, b, active=None):
    """(From, To) of the body line between pose bones a and b: the ancestor first when one is above
    the other, else the active one is To. BakeError when they are in different armatures."""
    if a.id_data != b.id_data:
        raise BakeError(f"bones {a.name!r} and {b.name!r} are in different armatures {a.id_data.name!r} and "
                        f"{b.id_data.name!r}: pick two bones of one armature")
    if a.name in {p.name for p in b.parent_recursive}:
        first, last = a, b
    elif b.name in {p.name for p in a.parent_recursive}:
        first, last = b, a
    else:
        first, last = (b, a) if active is not None and active.id_data == a.id_data and active.name == a.name \
            else (a, b)
    return first.name, last.name
