"""Per-intruder filters, association and track management, radar scheduling: pure.

Typed messages in and out; nothing here touches the network or a clock.
"""

from fusion.inputs import CameraFrame, Tick, apply_input
from fusion.messages import TrackState, track_state
from fusion.models import OwnshipState
from fusion.scheduler import RadarScheduler, SchedulerSettings
from fusion.tracker import RadarResult, Tracker, TrackerSettings

__all__ = ["CameraFrame", "OwnshipState", "RadarResult", "RadarScheduler", "SchedulerSettings",
           "Tick", "TrackState", "Tracker", "TrackerSettings", "apply_input", "track_state"]
