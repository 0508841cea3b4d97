"""Camera-cued long-dwell FMCW radar signal processing (papers 000, 001, 002).

Pure array code: numpy, scipy, OpenCV. Nothing here knows about simulation, fusion,
zenoh or MAVLink. The public entry points are those of CONTRACT.md section 3.
"""

from radar.profile import PROFILES, SPEED_OF_LIGHT, RadarProfile, adf24, radarlog77, xband_maas
from radar.range_estimation import METHODS, RangeSettings, estimate_range
from radar.types import Calibration, Cue, RangeFix

__all__ = [
    "METHODS", "PROFILES", "SPEED_OF_LIGHT", "Calibration", "Cue", "RadarProfile", "RangeFix",
    "RangeSettings", "adf24", "estimate_range", "radarlog77", "xband_maas",
]
