"""Replace the plant with a user-supplied FMU that has the same variables.

Builds ``SlipperyPlant.fmu`` from ``user_fmu/slippery_plant.py`` (a pythonfmu
slave reusing the model with low braked-wheel friction), then runs the paper's
first experiment on the standard plant and on the user's plant.  Only the
system's plant slot changes; the controller FMU and the master stay as they are.
"""

import shutil
import sys
import tempfile
from pathlib import Path

from pythonfmu import FmuBuilder

import mamr_cosim as mc
import mamr_cosim.model

HERE = Path(__file__).resolve().parent
OUT = Path("runs/examples/custom_plant")


def build_slippery_plant(dest):
    """Build SlipperyPlant.fmu into the folder ``dest``; return its path."""
    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / "slippery_model"            # the model code, bundled under its own name
        shutil.copytree(Path(mamr_cosim.model.__file__).parent, model,
                        ignore=shutil.ignore_patterns("__pycache__"))
        sys.path.insert(0, tmp)                         # pythonfmu imports the slave while building
        try:
            return FmuBuilder.build_FMU(HERE / "user_fmu" / "slippery_plant.py", dest=dest,
                                        project_files=[model])
        finally:
            sys.path.remove(tmp)


user_fmu = build_slippery_plant(OUT)
standard = mc.default_system()
slippery = mc.with_changes(standard, plant=user_fmu)   # or plant=mc.FmuUnit(user_fmu, "plant"), or any Unit

for label, system in (("standard MamrPlant", standard), (f"user {user_fmu.name}", slippery)):
    [sim] = mc.simulate("exp1", system, out_dir=OUT / label.split()[0])
    s = sim.summary
    state = f"parked after {s['time_to_park']:.2f} s" if s["parked"] else "NOT parked"
    x, y, deg = s["final_pose"]
    print(f"{label:>24}: {state}, final pose x={x:.4f} m y={y:.4f} m theta={deg:+.2f} deg, "
          f"position error {1000 * s['position_error']:.1f} mm, {s['brake_switches']} brake switches")
