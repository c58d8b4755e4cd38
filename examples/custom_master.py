"""Your own master loop: step MamrPlant.fmu and SmcController.fmu directly through fmpy.

This is what ``mamr_cosim.simulate`` does for you (Gauss-Seidel: the controller
steps on the plant's pose at t, then the plant on the controller's new
commands), written out with nothing but fmpy so that it can be changed freely.
"""

import math
import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import mamr_cosim as mc

H, T_STOP = 0.01, 60.0                    # communication step and time limit [s]
START, TARGET = (0.0, 1.0, 30.0), "2,0,0"  # start pose (m, m, deg); waypoints 'x,y,deg;...'


def load(path, name):
    """Instantiate an FMU; return it, its value references by name, and its unzip folder."""
    md = read_model_description(str(path))
    folder = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, folder


paths = mc.ensure_fmus()                  # MamrPlant.fmu and SmcController.fmu in the per-user cache
plant, p, plant_dir = load(paths["plant"], "plant")
ctrl, c, ctrl_dir = load(paths["controller"], "controller")
try:
    plant.setReal([p["x0"], p["y0"], p["theta0"]], [START[0], START[1], math.radians(START[2])])
    ctrl.setString([c["waypoints"]], [TARGET])
    plant.exitInitializationMode()
    ctrl.exitInitializationMode()

    k, parked = 0, False
    pose = plant.getReal([p["x"], p["y"], p["theta"]])
    while not parked and k * H < T_STOP:
        t = k * H                          # time is t0 + k h, never accumulated
        ctrl.setReal([c["x"], c["y"], c["theta"]], pose)
        ctrl.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        [force] = ctrl.getReal([c["F_d"]])
        brake_1, brake_2, parked = ctrl.getBoolean([c["brake_1"], c["brake_2"], c["parked"]])
        plant.setReal([p["F_d"]], [force])
        plant.setBoolean([p["brake_1"], p["brake_2"]], [brake_1, brake_2])
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        pose = plant.getReal([p["x"], p["y"], p["theta"]])
        k += 1
    x, y, theta = pose
    print(f"custom master: {'parked' if parked else 'NOT parked'} after {k * H:.2f} s ({k} steps) "
          f"at x={x:.6f} m y={y:.6f} m theta={math.degrees(theta):.4f} deg")
finally:
    for fmu, folder in ((ctrl, ctrl_dir), (plant, plant_dir)):
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
