"""The tracker's inputs as values: one place that applies them, live and on replay.

Everything the tracker ever sees is one of three events, each carrying the ownship state
it needs: a camera frame's detections, a radar dwell's result, and an output instant.
The application records these events; ``daa replay`` applies the recorded sequence to a
fresh tracker through :func:`apply_input` and so reproduces every track message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fusion.messages import TrackState
from fusion.models import OwnshipState
from fusion.tracker import RadarResult, Tracker


@dataclass(frozen=True)
class CameraFrame:
    """One exposure's detections (objects with ``az_rad``, ``el_rad``, ``cov_rad2``,
    ``score``), the ownship at the exposure time, and where they came from."""

    t_s: float
    detections: Sequence
    own: OwnshipState
    source: str = "sim"  # "sim" or "external"


@dataclass(frozen=True)
class Tick:
    """An output instant: maintain the tracks and report their states."""

    t_s: float
    own: OwnshipState


Input = CameraFrame | RadarResult | Tick


def apply_input(tracker: Tracker, event: Input) -> list[TrackState] | bool | None:
    """Feed one event; a :class:`Tick` returns the reported states, a radar result
    whether it was fused."""
    if isinstance(event, CameraFrame):
        tracker.process_camera(event.t_s, event.detections, event.own)
        return None
    if isinstance(event, RadarResult):
        return tracker.process_radar(event)
    if isinstance(event, Tick):
        return tracker.report(event.t_s, event.own)
    raise TypeError(f"not a tracker input: {type(event).__name__}")
