# SPDX-License-Identifier: GPL-3.0-or-later
"""What a bake may change on armatures, kept so that it can be put back exactly (a Bake All
cancelled half-way: nothing written). A bake writes an armature's keys (its action's F-curves, 4.4+:
its slot's; an action made when there was none), its bones' Inherit Scale, its pose bones' rotation
modes, and its stored motions; the snapshot holds each of them, in bulk."""

import bpy

from . import compat, store
from . import motion as M


class Snapshot:
    def __init__(self, armatures):
        self._kept = [self._keep(arm) for arm in armatures]

    @staticmethod
    def _keep(arm):
        action, fcurves = compat.existing_fcurves(arm)
        return {
            "arm": arm.name,
            "animation": arm.animation_data is not None,
            "action": action.name if action is not None else None,
            "keys": {(fc.data_path, fc.array_index): compat.read_keyframes(fc) for fc in fcurves},
            "inherit_scale": {b.name: b.inherit_scale for b in arm.data.bones},
            "rotation_mode": {p.name: p.rotation_mode for p in arm.pose.bones},
            "motions": [M.as_stored(m) for m in store.read(arm)],
            "active_motion": arm.spacetime_sketch.active_motion,
            "stamps": {m.name: (m.live_strokes, m.baked, tuple(m.baked_frames), m.baked_notice)
                       for m in arm.spacetime_sketch.motions},
        }

    def restore(self):
        """Puts every armature back as it was when the snapshot was taken."""
        for kept in self._kept:
            arm = bpy.data.objects.get(kept["arm"])
            if arm is None:
                continue
            action, fcurves = compat.existing_fcurves(arm)
            if kept["action"] is None and action is not None:  # (made by the bake)
                arm.animation_data.action = None
                if action.users == 0:
                    bpy.data.actions.remove(action)
            else:
                for fc in fcurves:
                    keys = kept["keys"].get((fc.data_path, fc.array_index))
                    if keys is None:  # (made by the bake)
                        compat.remove_fcurve(arm, action, fc)
                    else:
                        compat.write_keyframes(fc, keys)
            if not kept["animation"] and arm.animation_data is not None and arm.animation_data.action is None:
                arm.animation_data_clear()
            for name, value in kept["inherit_scale"].items():
                if arm.data.bones[name].inherit_scale != value:
                    arm.data.bones[name].inherit_scale = value
            for name, value in kept["rotation_mode"].items():
                if arm.pose.bones[name].rotation_mode != value:
                    arm.pose.bones[name].rotation_mode = value
            names = [m.name for m in kept["motions"]]
            for name in [n for n in store.names(arm) if n not in names]:
                store.remove(arm, name)
            for index, motion in enumerate(kept["motions"]):
                store.write(arm, motion, index=index)
            arm.spacetime_sketch.active_motion = kept["active_motion"]
            for name, (strokes, baked, frames, notice) in kept["stamps"].items():  # (the bake these keys are)
                item = arm.spacetime_sketch.motions[name]
                item.live_strokes, item.baked, item.baked_frames, item.baked_notice = strokes, baked, frames, notice

