"""Fit plant parameters to logged runs: ``mamr-cosim calibrate``.

A logged run gives the commands the robot was sent and the poses it was measured at.
The commands are replayed through the pure plant model (:class:`mamr_cosim.model.Plant`,
the code the MamrPlant FMU carries), held over each interval as the master holds them,
and :func:`scipy.optimize.least_squares` moves the named parameters until the simulated
poses match the measured ones.

The fit uses *multiple shooting*: each run is cut into segments of about ``segment``
seconds, and every segment starts from its own pose and velocity (x, y, theta, u, omega),
which are free variables of the fit, initialised from the measured poses.  An event the
model does not have (a slip on a dusty patch, a bump) then spoils one segment, not the
rest of the run, and an error in one parameter cannot grow over the whole run.

Intervals come from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 for the parameters,
with the segment variables eliminated (Schur complement), s^2 the residual variance.  The
residuals are weighted by the noise of each run, estimated from a first fit.

One concept per module:

- :mod:`.parameters`: the plant parameters by name, a checked PlantParams, a file's values
- :mod:`.logged_run`: :class:`LoggedRun`, built from logged times, commands and poses
- :mod:`.csv_log`, :mod:`.frames_log`, :mod:`.run_folder`: the three log readers (a plain
  CSV, a HIL frame log on the robot's clock, a run folder) and :func:`load_run`
- :mod:`.replay`: the commands replayed through the model or a plant unit, pose errors
- :mod:`.shooting`: segments and their initial states
- :mod:`.problem`: the least-squares problem
- :mod:`.intervals`: covariance, the t quantile, the 95 % intervals
- :mod:`.fit`: :func:`calibrate`
- :mod:`.result`, :mod:`.report`, :mod:`.toml_writer`, :mod:`.plots`: what it found, as
  data, text, a ``[plant]`` section and a figure
- :mod:`.cli`: the command

See docs/calibration.md for the formats, the method and its limits.
"""

from .cli import add_calibrate_parser, cmd_calibrate
from .csv_log import CSV_COLUMNS, load_csv
from .fit import calibrate
from .frames_log import load_frames_log
from .logged_run import LoggedRun, build_run
from .parameters import make_params, plant_parameter_names, read_params_file
from .replay import pose_rms, replay, simulate_free, simulate_segment
from .report import format_report
from .result import CalibrationResult, FittedParameter, RunFit
from .run_folder import HIL_TELEMETRY_LEAD, load_run, load_run_dir
from .shooting import SEGMENT
from .toml_writer import plant_toml

__all__ = ["CSV_COLUMNS", "HIL_TELEMETRY_LEAD", "SEGMENT", "CalibrationResult", "FittedParameter",
           "LoggedRun", "RunFit", "add_calibrate_parser", "build_run", "calibrate", "cmd_calibrate",
           "format_report", "load_csv", "load_frames_log", "load_run", "load_run_dir", "make_params",
           "plant_parameter_names", "plant_toml", "pose_rms", "read_params_file", "replay", "simulate_free",
           "simulate_segment"]
