"""The paper's first experiment (Figs. 9-10): park from C0 = [0, 1, 30 deg] to Cf = [2, 0, 0 deg]."""

import mamr_cosim as mc

system = mc.default_system()                             # MamrPlant.fmu + SmcController.fmu, built if needed
[sim] = mc.simulate("exp1", system, out_dir="runs/examples")
s = sim.summary
print(f"parked after {s['time_to_park']:.2f} s: position error {1000 * s['position_error']:.1f} mm, "
      f"heading error {s['heading_error_deg']:+.2f} deg, {s['brake_switches']} brake switches")
x, y = sim.column("plant.x"), sim.column("plant.y")     # numpy arrays, one sample per communication step
print(f"{len(x)} samples, lowest y {y.min():+.3f} m; record in {sim.csv_path}")
print("figures:", *mc.plot(sim))
