"""Conflict logic: closest point of approach of each track and an alert level.

With relative position ``r`` and velocity ``v`` (intruder minus ownship), the time of
closest approach is ``t = -r.v / |v|^2`` (clipped at 0) and the miss distance ``|r + v t|``.
``warning`` when the miss distance is under ``warning_m`` within ``warning_s``,
``advisory`` under ``advisory_m`` within ``advisory_s``, else ``none``. Deliberately simple:
the autopilot's own avoidance (ArduPilot AVD, PX4 traffic avoidance) acts on the
``ADSB_VEHICLE`` reports; this is the tracker's summary for operators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ConflictSettings:
    warning_m: float = 150.0
    warning_s: float = 20.0
    advisory_m: float = 500.0
    advisory_s: float = 45.0


def closest_approach(rel_pos, rel_vel) -> tuple[float, float]:
    """``(t_cpa >= 0, miss distance)`` of straight-line relative motion."""
    r = np.asarray(rel_pos, dtype=float)
    v = np.asarray(rel_vel, dtype=float)
    vv = float(v @ v)
    t = max(0.0, -float(r @ v) / vv) if vv > 1e-9 else 0.0
    return t, float(np.linalg.norm(r + v * t))


def alert(rel_pos, rel_vel, settings: ConflictSettings | None = None) -> str:
    st = settings or ConflictSettings()
    t, d = closest_approach(rel_pos, rel_vel)
    if d < st.warning_m and t <= st.warning_s:
        return "warning"
    if d < st.advisory_m and t <= st.advisory_s:
        return "advisory"
    return "none"
