"""Ownship state from the autopilot (``--ownship mavlink``).

:class:`LiveOwnship` has the interface of :class:`sim.scenario.Ownship` (``position``,
``velocity``, ``acceleration``, ``attitude`` of time), so the simulated sensors and the
tracker use the live vehicle exactly as they use a scripted one. Samples come from
``GLOBAL_POSITION_INT`` (lat, lon, AMSL altitude, NED velocity) and ``ATTITUDE`` (roll,
pitch, yaw), stamped on the application's clock through the autopilot's
``time_boot_ms`` (so network jitter does not enter the kinematics; a jump of the offset,
e.g. an autopilot reboot, re-anchors it). Between samples position is interpolated,
after the last one extrapolated at its velocity: a dropout degrades the state gracefully,
and :meth:`age` tells the application how stale it is.

:func:`origin_under` places a scenario's NED origin so that the live vehicle is where the
scenario's ownship starts: the simulated intruders then fly their scripted paths around
the real (or SITL) aircraft.
"""

from __future__ import annotations

import bisect
import math
import threading
from collections import deque

import numpy as np

from frames import GeodeticOrigin, rotation_from_rpy


def origin_under(lat_deg: float, lon_deg: float, alt_m: float,
                 ownship_start_ned_m) -> GeodeticOrigin:
    """The origin that puts the geodetic point ``(lat, lon, alt AMSL)`` at
    ``ownship_start_ned_m`` in its local NED frame."""
    start = np.asarray(ownship_start_ned_m, dtype=float)
    org = GeodeticOrigin(float(lat_deg), float(lon_deg), float(alt_m))
    org = GeodeticOrigin(*(float(v) for v in org.to_geodetic(-start)))
    for _ in range(3):  # the frames of two points differ by more than a shift: iterate to 1 um
        err = org.to_ned(lat_deg, lon_deg, alt_m) - start
        org = GeodeticOrigin(*(float(v) for v in org.to_geodetic(err)))
    return org


class _BootClock:
    """Maps autopilot ``time_boot_ms`` to the application clock."""

    def __init__(self, jump_s: float = 0.5) -> None:
        self.offset: float | None = None
        self.jump_s = jump_s

    def __call__(self, t_recv: float, time_boot_ms: int | None) -> float:
        if time_boot_ms is None:
            return t_recv
        boot = time_boot_ms / 1000.0
        if self.offset is None or abs(t_recv - (boot + self.offset)) > self.jump_s:
            self.offset = t_recv - boot
        return boot + self.offset


class LiveOwnship:
    """Kinematics of the live vehicle in the NED frame of ``origin`` (module docstring)."""

    def __init__(self, origin: GeodeticOrigin, history_s: float = 30.0) -> None:
        self.origin = origin
        self.history_s = history_s
        self._pos: deque = deque()  # (t, p, v)
        self._att: deque = deque()  # (t, R)
        self._lock = threading.Lock()
        self._pos_clock = _BootClock()
        self._att_clock = _BootClock()

    # ---- samples -------------------------------------------------------------------------
    def add_position(self, t_recv: float, lat_deg: float, lon_deg: float, alt_m: float,
                     vel_ned_mps, time_boot_ms: int | None = None) -> None:
        vals = (lat_deg, lon_deg, alt_m, *vel_ned_mps)
        if not all(math.isfinite(v) for v in vals) or abs(lat_deg) > 90:
            raise ValueError(f"ownship position sample is not valid: {vals}")
        t = self._pos_clock(t_recv, time_boot_ms)
        p = self.origin.to_ned(lat_deg, lon_deg, alt_m)
        self._append(self._pos, (t, p, np.asarray(vel_ned_mps, dtype=float)))

    def add_attitude(self, t_recv: float, roll: float, pitch: float, yaw: float,
                     time_boot_ms: int | None = None) -> None:
        if not all(math.isfinite(v) for v in (roll, pitch, yaw)):
            raise ValueError(f"ownship attitude sample is not valid: {(roll, pitch, yaw)}")
        t = self._att_clock(t_recv, time_boot_ms)
        self._append(self._att, (t, rotation_from_rpy(roll, pitch, yaw)))

    def _append(self, buf: deque, sample: tuple) -> None:
        with self._lock:
            if buf and sample[0] < buf[-1][0]:
                buf.clear()  # time went backwards: start over
            elif buf and sample[0] == buf[-1][0]:
                buf.pop()
            buf.append(sample)
            while buf and buf[-1][0] - buf[0][0] > self.history_s:
                buf.popleft()

    @property
    def ready(self) -> bool:
        return bool(self._pos)

    def age(self, t: float) -> float:
        """Seconds since the last position sample (inf before the first)."""
        with self._lock:
            return t - self._pos[-1][0] if self._pos else math.inf

    # ---- the Ownship interface ---------------------------------------------------------
    def _state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        t = float(t)
        with self._lock:
            if not self._pos:
                raise RuntimeError("no ownship position from the autopilot yet")
            times = [s[0] for s in self._pos]
            k = bisect.bisect_right(times, t)
            if k == 0 or k == len(times):
                t0, p0, v0 = self._pos[0] if k == 0 else self._pos[-1]
                return p0 + v0 * (t - t0), v0.copy()
            (ta, pa, va), (tb, pb, vb) = self._pos[k - 1], self._pos[k]
        w = (t - ta) / (tb - ta)
        return pa + w * (pb - pa), va + w * (vb - va)

    def position(self, t) -> np.ndarray:
        return self._state(t)[0]

    def velocity(self, t) -> np.ndarray:
        return self._state(t)[1]

    def acceleration(self, t) -> np.ndarray:
        return np.zeros(3)

    def attitude(self, t: float) -> np.ndarray:
        """NED-from-body rotation: the latest ATTITUDE at or before ``t``; level along the
        velocity before the first one."""
        with self._lock:
            if self._att:
                times = [s[0] for s in self._att]
                k = max(bisect.bisect_right(times, float(t)) - 1, 0)
                return self._att[k][1]
        v = self.velocity(t)
        yaw = math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) > 0.5 else 0.0
        return rotation_from_rpy(0.0, 0.0, yaw)
