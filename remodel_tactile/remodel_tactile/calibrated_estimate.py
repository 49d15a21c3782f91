"""One finger's calibrated wire estimate, from its calibration and the estimator asked for (core, no rclpy).

wire_params_node publishes it on ``wire_estimate_FXXX`` from the frames it receives; read_sensor_node
does the same in its own process with ``fit_wire_estimate`` (no DDS hop for the 500 Hz frames). Both
build it here, so that the choice of estimator, the fall-back to the refined fit where a calibration
holds no learned response, and the standard deviations are one piece of code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy.typing as npt

from . import learned_fit, refined_fit
from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, PadLayout
from .learned_fit import LearnedWireEstimator
from .refined_fit import RefinedCalibration, RefinedWireEstimator
from .wire_fit import WireFit

ESTIMATORS = ("learned", "refined")


@dataclass(frozen=True)
class CalibratedEstimate:
    """The wire on one frame. Without contact the pose is zero and the deviations NaN."""

    in_contact: bool
    offset_mm: float
    angle_rad: float
    offset_std_mm: float
    angle_std_rad: float
    load_tilt: float  # the load's change along the wire, per 10 mm, as a fraction (learned estimator only)


class CalibratedWireEstimator:
    """The learned response's fit where ``estimator`` is ``learned`` and the calibration holds one, else
    the refined profile fit (uncalibrated where ``calibration`` is None).

    Raises InvalidValueError for an unknown estimator and ConfigurationError where the calibration's
    gains do not match the pad.
    """

    def __init__(
        self,
        calibration: RefinedCalibration | None,
        estimator: str = "learned",
        layout: PadLayout = DEFAULT_LAYOUT,
        contact_threshold_v: float = 0.05,
        max_iterations: int = 8,
    ) -> None:
        if estimator not in ESTIMATORS:
            raise InvalidValueError(f"estimator '{estimator}' is not one of {', '.join(ESTIMATORS)}")
        self.calibrated = calibration is not None
        # Uncalibrated: unit gains for this pad's cells (the defaults are a 5 x 5 pad's).
        refined_calibration = calibration or RefinedCalibration(gains=(1.0,) * layout.cell_count)
        self.refined = RefinedWireEstimator(
            refined_calibration, layout=layout, contact_threshold_v=contact_threshold_v, max_iterations=max_iterations
        )
        self.learned: LearnedWireEstimator | None = None
        if estimator == "learned" and calibration is not None and calibration.learned is not None:
            self.learned = LearnedWireEstimator(
                calibration.learned, layout=layout, contact_threshold_v=contact_threshold_v
            )
        # Asked for the learned response and given a calibration without one: the refined fit is used.
        self.fell_back = estimator == "learned" and self.learned is None

    @property
    def kind(self) -> str:
        """The estimator in use: ``learned`` or ``refined``."""
        return "learned" if self.learned is not None else "refined"

    def estimate(self, delta_v: npt.ArrayLike, seed: WireFit) -> CalibratedEstimate:
        """The wire on one frame of offset-removed voltages (volts, cell order); ``seed`` is Algorithm 1's
        fit of the same frame (the refined fit's contact decision and start; the learned fit makes its own)."""
        if self.learned is not None:
            learned = self.learned.estimate(delta_v, seed=seed)
            return CalibratedEstimate(
                learned.in_contact,
                learned.offset_mm,
                learned.angle_rad,
                learned.offset_std_mm,
                learned.angle_std_rad,
                learned.load_tilt,
            )
        refined = self.refined.estimate(delta_v, seed=seed)
        offset_std_mm, angle_std_rad = self.refined.uncertainty(delta_v, refined)
        return CalibratedEstimate(
            refined.in_contact, refined.offset_mm, refined.angle_rad, offset_std_mm, angle_std_rad, 0.0
        )


def warm_up(estimator: str) -> None:
    """Compile the kernels ``estimator`` may use now (seconds on a cold cache), not on the first frame."""
    refined_fit.warm_up()
    if estimator == "learned":
        learned_fit.warm_up()
