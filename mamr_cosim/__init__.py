"""mamr-cosim: FMI co-simulation of sliding mode parking control for the MAMR.

The public API (see ``docs/api.md``)::

    import mamr_cosim as mc

    system = mc.default_system()                    # builds the FMUs into build/fmus if needed
    [sim] = mc.simulate("exp1", system, out_dir="runs/exp1")
    x, y = sim.column("plant.x"), sim.column("plant.y")

Names are imported on first use, so ``import mamr_cosim`` stays cheap and does
not load fmpy or numpy (the FMUs bundle ``mamr_cosim.model``, whose import runs
this file first).
"""

import importlib

# public name -> module that defines it
_EXPORTS = {
    # FMUs
    "DEFAULT_FMU_DIR": "api", "fmu_paths": "api", "build_fmus": "api", "ensure_fmus": "api",
    # systems and units
    "SystemDescription": "system", "CONNECTIONS": "system", "default_system": "api",
    "with_changes": "api", "make_unit": "system", "with_params": "api", "with_sensor": "system",
    "load_params": "params_file", "ModelSensorUnit": "cosim.units",
    "Unit": "cosim.units", "Variable": "cosim.units", "ModelPlantUnit": "cosim.units",
    "ModelControllerUnit": "cosim.units", "FmuUnit": "cosim.fmi",
    # scenarios and runs
    "SCENARIOS": "scenarios", "manoeuvre": "api", "scenario_runs": "api",
    "simulate": "api", "iter_simulate": "api", "run_scenario": "runner", "Simulation": "api",
    "Execution": "cosim.execution", "Connection": "cosim.execution", "RunResult": "cosim.execution",
    "Observer": "cosim.execution", "CsvRecorder": "cosim.execution", "BranchingRun": "cosim.branch",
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
