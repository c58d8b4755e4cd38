"""Play a schedule open loop through the normal run path (the plant FMU, or any plant slot).

The schedule sits in the controller slot as :class:`~mamr_cosim.parking.schedule_unit.ScheduleControllerUnit`
(the identification schedule's player), the plant is what the slot gets (default: the
plant FMU); the run ends one step after the schedule.  The same as ``mamr-cosim run
--controller schedule:FILE`` will do.
"""

import math
from dataclasses import fields

from ..model import PlantParams
from ..model.params import PLANT


def play_schedule(schedule, start, plant_params=None, step=0.01, plant=None, fmu_dir=None, out_dir=None):
    """Run ``schedule`` from ``start`` on a plant slot; return the final pose and the summary.

    Parameters
    ----------
    schedule : CommandSchedule
        What to play (e.g. ``CommandSchedule.from_csv("schedule.csv")``).
    start : tuple
        Start pose (x [m], y [m], heading [deg]), at rest.
    plant_params : PlantParams, optional
        Plant parameters (set on the plant unit where they differ from the defaults).
    step : float
        Communication step [s].
    plant : str, Path or Unit, optional
        Plant slot: an FMU path or ``"model"``; default the plant FMU of ``fmu_dir``
        (built if missing).
    fmu_dir : str or Path, optional
        Folder of the FMUs (default: the per-user cache).
    out_dir : str or Path, optional
        Run folder to write.

    Returns
    -------
    dict
        ``final_pose`` (x, y, deg) and ``summary`` (the run's summary).
    """
    from ..parking.manoeuvre import Manoeuvre
    from ..parking.run import run_scenario
    from ..parking.schedule_unit import ScheduleControllerUnit
    from ..parking.system import SystemDescription

    if plant is None:
        from ..fmu.build import ensure_fmus
        plant = ensure_fmus(fmu_dir)["MamrPlant"]
    p = plant_params if plant_params is not None else PlantParams()
    default = PlantParams()
    changed = {f.name: getattr(p, f.name) for f in fields(PlantParams)
               if f.name != PLANT.fault.name and getattr(p, f.name) != getattr(default, f.name)}
    start = tuple(float(v) for v in start[:3])
    run = Manoeuvre("schedule", start, (start + (0,),))
    n = int(math.ceil(schedule.duration / step - 1e-9)) + 1
    system = SystemDescription(plant=plant, controller=ScheduleControllerUnit(schedule),
                               plant_parameters=changed, step=step, stop_time=n * step, stop_when=None)
    summary, _ = run_scenario(run, system, out_dir)
    return {"final_pose": tuple(summary["final_pose"]), "summary": summary}
