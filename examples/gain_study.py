"""Gain study: change the controller's reaching-phase heading gain Kp between runs and plot the effect.

Each run is the paper's first experiment with one FMU parameter of SmcController
set differently; the FMUs themselves are not rebuilt.
"""

from pathlib import Path

import mamr_cosim as mc
from mamr_cosim.plots import compare_figure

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

# each run its own colour, line style and end marker: the three paths nearly coincide
fig = compare_figure({f"Kp = {kp:g}": sim.as_arrays() for kp, sim in runs.items()},
                     title="path, C0=[0,1,30] to Cf=[2,0,0]")
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "gain_study.png", dpi=150)
print(f"figure: {OUT / 'gain_study.png'}")
