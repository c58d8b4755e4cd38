"""Gain study: change the controller's reaching-phase heading gain Kp between runs and plot the effect.

Each run is the paper's first experiment with one FMU parameter of SmcController
set differently; the FMUs themselves are not rebuilt.
"""

import math
from pathlib import Path

from matplotlib.figure import Figure

import mamr_cosim as mc

GAINS = (10.0, 16.0, 24.0)                # Kp [N/rad]; 16 is the default
OUT = Path("runs/examples/gain_study")

base = mc.default_system()
runs = {}
print(f"{'Kp [N/rad]':>10}  {'park [s]':>8}  {'pos err [mm]':>12}  {'head err [deg]':>14}  "
      f"{'brake switches':>14}")
for kp in GAINS:
    system = mc.with_changes(base, controller_parameters={"Kp": kp})
    [sim] = mc.simulate("exp1", system)
    runs[kp] = sim
    s = sim.summary
    park = f"{s['time_to_park']:.2f}" if s["parked"] else "-"
    print(f"{kp:10.1f}  {park:>8}  {1000 * s['position_error']:12.1f}  {s['heading_error_deg']:+14.2f}  "
          f"{s['brake_switches']:14d}")

fig = Figure(figsize=(9, 3.4), layout="constrained")
path_ax, heading_ax = fig.subplots(1, 2)
for kp, sim in runs.items():
    d = sim.as_arrays()
    path_ax.plot(d["plant.x"], d["plant.y"], label=f"Kp = {kp:g}")
    heading_ax.plot(d["time"], [math.degrees(v) for v in d["plant.theta"]], label=f"Kp = {kp:g}")
path_ax.set(xlabel="x [m]", ylabel="y [m]", title="path, C0=[0,1,30] to Cf=[2,0,0]", aspect="equal")
heading_ax.set(xlabel="t [s]", ylabel="theta [deg]", title="heading")
for ax in (path_ax, heading_ax):
    ax.grid(alpha=0.3)
    ax.legend()
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "gain_study.png", dpi=150)
print(f"figure: {OUT / 'gain_study.png'}")
