# SPDX-License-Identifier: GPL-3.0-or-later
"""The body line from what is selected in pose mode, without an operator: two bones of one armature.

Pose mode can hold several armatures at once, so two selected bones may belong to different ones.
"""

from .errors import BakeError


def chain_from_selection(context):
    """(armature object name, first bone name, last bone name) from the two selected pose bones.

    The first is the ancestor when one bone is above the other (root, then tip); otherwise the
    active bone is the last (it is the one picked last). Raises BakeError unless exactly two bones
    of one armature are selected.
    """
    bones = list(getattr(context, "selected_pose_bones", None) or [])
    if len(bones) != 2:
        count = len(bones)
        where = " (in pose mode)" if count == 0 else ""
        raise BakeError(f"select exactly two bones{where}, {count} {'is' if count == 1 else 'are'} selected")
    a, b = bones
    if a.id_data != b.id_data:
        raise BakeError(f"bones {a.name!r} and {b.name!r} are in different armatures {a.id_data.name!r} and "
                        f"{b.id_data.name!r}: pick two bones of one armature")
    if a.name in {p.name for p in b.parent_recursive}:
        first, last = a, b
    elif b.name in {p.name for p in a.parent_recursive}:
        first, last = b, a
    else:
        active = getattr(context, "active_pose_bone", None)
        first, last = (b, a) if active is not None and active.id_data == a.id_data and active.name == a.name \
            else (a, b)
    return a.id_data.name, first.name, last.name
