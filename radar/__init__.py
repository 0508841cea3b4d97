"""Camera-cued long-dwell FMCW radar signal processing (papers 000, 001, 002).

Pure array code: numpy, scipy, OpenCV. Nothing here knows about simulation, fusion,
zenoh or MAVLink. The public entry points are those of CONTRACT.md section 3.
"""

from radar.profile import PROFILES, SPEED_OF_LIGHT, RadarProfile, adf24, radarlog77, xband_maas

__all__ = ["PROFILES", "SPEED_OF_LIGHT", "RadarProfile", "adf24", "radarlog77", "xband_maas"]
