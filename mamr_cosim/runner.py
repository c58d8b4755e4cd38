"""Compatibility: the run function lives in :mod:`mamr_cosim.parking.run`."""

from .parking.run import (  # noqa: F401
    TUNED_STEP,
    TUNED_SUBSTEP_MAX,
    ControllerStop,
    RunFolderLock,
    SystemDescription,
    build_execution,
    execute,
    last_run_dir,
    run_parameters,
    run_scenario,
    stop_label,
    tuning_warnings,
)
