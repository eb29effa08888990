"""The scenario's wind: ``[wind]`` speed and direction, constant or a schedule (docs/wind.md).

``direction_deg`` is meteorological: where the wind blows FROM, degrees clockwise from north; the
fire moves downwind, at the scenario-frame angle (x east, y north, counter-clockwise from +x)
``phi = -pi/2 - radians(direction_deg)`` (mod 2 pi).  ``speed_mps`` is the open wind 20 ft (6.1 m)
above the vegetation.  A ``schedule = [[t_s, speed_mps, direction_deg], ...]`` (t_s strictly
increasing from 0) steps: the latest entry at or before t holds (``scenario.parse_wind`` reads it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

__all__ = ["Wind", "downwind_angle"]


def downwind_angle(direction_deg: float) -> float:
    """Scenario-frame angle (rad, counter-clockwise from east) the wind blows TOWARDS, [0, 2 pi)."""
    return (-0.5 * math.pi - math.radians(direction_deg)) % (2.0 * math.pi)


@dataclass(frozen=True)
class Wind:
    t_s: np.ndarray            # (m,) schedule times, t_s[0] = 0
    speed_mps: np.ndarray      # (m,) 20-ft open wind speed
    direction_deg: np.ndarray  # (m,) FROM, clockwise from north

    def at(self, t: float) -> tuple[float, float]:
        """(speed_mps, downwind angle phi) at sim time t: the latest entry at or before t."""
        i = max(int(np.searchsorted(self.t_s, t + 1e-9, side="right")) - 1, 0)
        return float(self.speed_mps[i]), downwind_angle(float(self.direction_deg[i]))

    @property
    def constant(self) -> bool:
        return self.t_s.shape[0] == 1
