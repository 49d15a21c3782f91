"""REMODEL cable vision: image conversion, cable model and grasp frame, camera pose.

Work in progress (issue 4): so far the Image <-> numpy conversion
(:mod:`image_conversion`) and the package's errors (:mod:`errors`).
"""

__version__ = "0.1.0"
