"""What a calibration found: the fitted parameters with their intervals, per-run figures, warnings."""

import math
from dataclasses import dataclass, field


@dataclass
class FittedParameter:
    """A fitted value with its 95 % interval (value +- half_width).

    Attributes
    ----------
    name : str
    value : float
    initial : float
        Where the fit started.
    std : float
        Standard deviation.
    half_width : float
        Of the 95 % interval (infinite when the runs do not determine it alone).
    """

    name: str
    value: float
    initial: float
    std: float
    half_width: float

    def to_json(self):
        """The fields as a dict (``std``/``half_width`` None when infinite)."""
        fin = math.isfinite(self.half_width)
        return {"name": self.name, "value": self.value, "initial": self.initial,
                "std": self.std if fin else None, "ci95": [self.value - self.half_width,
                                                          self.value + self.half_width] if fin else None,
                "half_width_95": self.half_width if fin else None}


@dataclass
class RunFit:
    """Fit figures of one run (RMS in metres and radians; ``noise_*`` the 1/weight the fit used)."""

    name: str
    source: str
    samples: int
    segments: int
    rms_position_before: float
    rms_heading_before: float
    rms_position: float
    rms_heading: float
    free_rms_position_before: float
    free_rms_position: float
    noise_position: float
    noise_heading: float

    def to_json(self):
        """The fields as a dict (RMS in metres and degrees)."""
        return {"name": self.name, "source": self.source, "samples": self.samples, "segments": self.segments,
                "rms_position_m": self.rms_position, "rms_heading_deg": math.degrees(self.rms_heading),
                "rms_position_before_m": self.rms_position_before,
                "rms_heading_before_deg": math.degrees(self.rms_heading_before),
                "free_run_rms_position_m": self.free_rms_position,
                "free_run_rms_position_before_m": self.free_rms_position_before}


@dataclass
class CalibrationResult:
    """What :func:`~mamr_cosim.calibration.calibrate` found.

    ``dof`` is the residual degrees of freedom the intervals' t quantile was taken at.
    """

    parameters: list
    runs: list
    correlation: list
    warnings: list
    values: dict              # every plant parameter the fitted plant has (fitted and fixed)
    fixed: dict               # the non-fitted values that did not come from the defaults
    nfev: int
    wall_time: float
    message: str
    # for the figures: per run, measured / before / after segment-wise and free simulations
    traces: list = field(default_factory=list, repr=False)
    dof: int = 0

    def to_json(self):
        """One JSON-able dict: parameters, runs, correlation, warnings, values."""
        return {"parameters": [p.to_json() for p in self.parameters],
                "runs": [r.to_json() for r in self.runs],
                "correlation": {"names": [p.name for p in self.parameters], "matrix": self.correlation},
                "warnings": list(self.warnings), "plant": dict(self.values), "fixed": dict(self.fixed),
                "model_evaluations": self.nfev, "wall_time": self.wall_time, "message": self.message}
