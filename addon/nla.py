# SPDX-License-Identifier: GPL-3.0-or-later
"""The NLA's time as plain numbers (no bpy): which action frame a strip shows at a scene frame.

Follows Blender's `nlastrip_get_frame_actionclip` (its evaluation mode), so that keys written at the
frames this gives are what Blender shows at the scene frames: same in 4.3 to 5.2.
"""

from dataclasses import dataclass

import numpy as np

from .errors import BakeError

_EPS = 1e-4  # frames: Blender stores strip times as float32


@dataclass(frozen=True)
class StripTime:
    """An action strip's timing, as NlaStrip has it."""
    name: str
    frame_start: float
    frame_end: float
    action_frame_start: float
    action_frame_end: float
    scale: float = 1.0
    repeat: float = 1.0
    reverse: bool = False

    def scene_to_action(self, frames):
        """The action frames the strip shows at scene frames (F floats, inside the strip and within
        one of its repeats, or BakeError: there one action frame would have to show two poses, or
        the strip holds one pose)."""
        frames = np.asarray(frames, dtype=np.float64)
        first, last = float(frames.min()), float(frames.max())
        if first < self.frame_start - _EPS or last > self.frame_end + _EPS:
            raise BakeError(f"frames {first:g}-{last:g} are not all inside the strip {self.name!r} being tweaked "
                            f"(frames {self.frame_start:g}-{self.frame_end:g}): bake inside the strip, or leave "
                            "NLA tweak mode")
        scale = abs(self.scale) or 1.0
        repeat = self.repeat or 1.0
        length = self.action_frame_end - self.action_frame_start
        if abs(length) < 1e-6:
            length = 1.0
        cycle = length * scale
        offset = frames - self.frame_start
        index = np.floor(offset / cycle + 1e-9)
        within = offset - index * cycle
        # Blender: at the strip's very end, with whole repeats, the last repeat's end (not the next start).
        at_end = (np.abs(frames - self.frame_end) < _EPS) & (abs(repeat - round(repeat)) < 1e-6)
        index = np.where(at_end, round(repeat) - 1, index)
        within = np.where(at_end, cycle, within)
        if index.min() != index.max():
            raise BakeError(f"frames {first:g}-{last:g} run over more than one repeat of the strip {self.name!r} "
                            f"being tweaked (a repeat is {cycle:g} frames from frame {self.frame_start:g}): "
                            "bake within one repeat")
        if self.reverse:
            return self.action_frame_end - within / scale
        return self.action_frame_start + within / scale


def identity(frames):
    """Scene frames as action frames: an action that is not in an NLA strip plays at scene time."""
    return np.asarray(frames, dtype=np.float64)
