"""Per-intruder filters, association and track management, radar scheduling: pure.

Typed messages in and out; nothing here touches the network or a clock.
"""

from fusion.messages import TrackState, track_state
from fusion.models import OwnshipState
from fusion.scheduler import RadarScheduler, SchedulerSettings
from fusion.tracker import RadarResult, Tracker, TrackerSettings

__all__ = ["OwnshipState", "RadarResult", "RadarScheduler", "SchedulerSettings", "TrackState",
           "Tracker", "TrackerSettings", "track_state"]
