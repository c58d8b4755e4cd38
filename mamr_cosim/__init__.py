"""mamr-cosim: FMI co-simulation of sliding mode parking control for the MAMR.

The public API (see ``docs/api.md``)::

    import mamr_cosim as mc

    system = mc.default_system()                    # builds the FMUs into the per-user cache if needed
    [sim] = mc.simulate("exp1", system, out_dir="runs/exp1")
    x, y = sim.column("plant.x"), sim.column("plant.y")

Names are imported on first use, so ``import mamr_cosim`` stays cheap and does
not load fmpy or numpy (the FMUs bundle ``mamr_cosim.model``, whose import runs
this file first).
"""

import importlib

from . import compiled as _compiled

# the model modules compiled by ``mamr-cosim compile`` for these sources, when there are
# (mamr_cosim.compiled: same results, faster); before any of them is imported
_compiled.install()

# public name -> module that defines it
_EXPORTS = {
    # FMUs
    "default_fmu_dir": "api", "fmu_paths": "api", "build_fmus": "api", "ensure_fmus": "api",
    # systems and units
    "SystemDescription": "parking.system", "CONNECTIONS": "parking.roles", "default_system": "api",
    "with_changes": "api", "make_unit": "parking.unit_spec", "unit_kind": "parking.unit_spec",
    "with_params": "api", "with_sensor": "parking.system",
    "load_params": "params_file", "ModelSensorUnit": "parking.model_units",
    "Unit": "cosim.units", "Variable": "cosim.units", "ModelPlantUnit": "parking.model_units",
    "ModelControllerUnit": "parking.model_units", "FmuUnit": "cosim.fmi",
    # scenarios and runs
    "SCENARIOS": "parking.scenarios", "Manoeuvre": "parking.manoeuvre", "manoeuvre": "api",
    "scenario_runs": "api", "simulate": "api", "iter_simulate": "api", "run_scenario": "parking.run",
    "execute": "parking.run", "Outcome": "parking.outcome", "Simulation": "api",
    "Execution": "cosim.execution", "Connection": "cosim.execution", "RunResult": "cosim.execution",
    "Observer": "cosim.execution", "CsvRecorder": "cosim.execution", "BranchingRun": "cosim.branch",
    "Manipulator": "cosim.manipulators", "StopWhen": "cosim.manipulators",
    "InputOverride": "cosim.manipulators", "WallClockLimit": "cosim.manipulators",
    # results
    "read_trajectory": "api", "write_csv": "api", "plot": "api",
    # regression check
    "verify_scenarios": "verify", "VerifyReport": "verify", "VerifyCase": "verify",
    # errors
    "ConfigError": "errors", "CosimError": "errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mamr_cosim' has no attribute '{name}'")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
