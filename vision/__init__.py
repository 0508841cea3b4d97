"""The camera model and the synthetic detector: pure, like ``radar``."""

from vision.camera import CameraModel
from vision.detector import CameraDetection, DetectorSettings, SyntheticDetector, frame_times

__all__ = ["CameraDetection", "CameraModel", "DetectorSettings", "SyntheticDetector",
           "frame_times"]
