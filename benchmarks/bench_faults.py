"""Fault monitor: false alarms over the envelope, detection per fault and onset, cost per step.

    python benchmarks/bench_faults.py [--envelope 200] [--faulty 120] [--seed 14] [--stop-time 20]

1. False alarms: ``--envelope`` fault-free manoeuvres of issue 12's envelope
   (:func:`mamr_cosim.fault_check.envelope_case`: mu_k 0.2-1.0, mass 2-6 kg, brake delays
   up to 30 ms, motor lag up to 20 ms, mocap latency up to 20 ms and noise up to 1 mm /
   0.3 deg), the paper controller in the loop: how many the monitor flags, and with what.
2. Detection: each fault at two onsets (0.5 s: before the first pivot ends; 4.0 s: mid-slide)
   across the nine paper runs, (a) ideal plant and mocap, (b) the slowest actuators with the
   worst mocap: how many are named right, named wrong, or missed within ``--stop-time``;
   percentiles of the delay after the onset and after the failed actuator is first called
   on (``exercised``).
3. Faults over the envelope: ``--faulty`` envelope manoeuvres, each with a random fault
   beginning at a random time in [0, 6] s: right / wrong / missed per fault and the delay
   after the failed actuator is first called on.
4. Cost: microseconds per ``FaultMonitor.update`` on a noisy run.
"""

import argparse
import math
import random
import time

from mamr_cosim.fault_check import NOISY_MOCAP, PAPER_RUNS, SLOW_ACTUATORS, envelope_case, monitored_run
from mamr_cosim.model import PlantParams
from mamr_cosim.model.fault_monitor import FaultMonitor
from mamr_cosim.model.params import FAULTS

ONSETS = (0.5, 4.0)


def _pct(values, q):
    if not values:
        return math.nan
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


def false_alarms(n, seed, stop_time):
    rng = random.Random(seed)
    flagged = []
    parked = 0
    for _ in range(n):
        run, plant, sensor = envelope_case(rng)
        m = monitored_run(run, plant, sensor, stop_time=stop_time)
        parked += m.parked
        if m.fault:
            flagged.append((run.name, round(plant.m, 2), round(plant.mu_k, 2), m.named, m.evidence))
    print(f"false alarms: {len(flagged)} of {n} fault-free envelope manoeuvres "
          f"(seed {seed}; {parked} parked within {stop_time:g} s)")
    for f in flagged:
        print("   ", f)


def detection(stop_time):
    print("\ndetection across the nine paper runs (right / wrong / missed; delays [s]: "
          "median and 90th percentile after the onset, after the actuator is first called on)")
    print(f"{'fault':12s} {'onset':>5s} {'setting':8s} {'right':>5s} {'wrong':>5s} {'missed':>6s}"
          f" {'d50':>6s} {'d90':>6s} {'ex50':>6s} {'ex90':>6s}  wrong names")
    for fault in FAULTS[1:]:
        for onset in ONSETS:
            for setting, sensor, real in (("ideal", None, {}), ("rig", NOISY_MOCAP, SLOW_ACTUATORS)):
                right = wrong = missed = 0
                delays, exercised, names = [], [], []
                for run in PAPER_RUNS:
                    m = monitored_run(run, PlantParams(fault=fault, fault_time=onset, **real), sensor,
                                      stop_time=stop_time)
                    if not m.fault:
                        missed += 1
                    elif m.named == fault:
                        right += 1
                        delays.append(m.delay)
                        if not math.isnan(m.exercised):
                            exercised.append(m.delay_exercised)
                    else:
                        wrong += 1
                        names.append(m.named)
                print(f"{fault:12s} {onset:5.1f} {setting:8s} {right:5d} {wrong:5d} {missed:6d}"
                      f" {_pct(delays, 50):6.2f} {_pct(delays, 90):6.2f}"
                      f" {_pct(exercised, 50):6.2f} {_pct(exercised, 90):6.2f}"
                      f"  {','.join(sorted(set(names)))}")


def faulty_envelope(n, seed, stop_time):
    rng = random.Random(seed + 1)
    rows = {f: [0, 0, 0, [], []] for f in FAULTS[1:]}
    for _ in range(n):
        fault = rng.choice(FAULTS[1:])
        onset = rng.uniform(0.0, 6.0)
        run, plant, sensor = envelope_case(rng, fault, onset)
        m = monitored_run(run, plant, sensor, stop_time=stop_time)
        row = rows[fault]
        if not m.fault:
            row[2] += 1
        elif m.named == fault:
            row[0] += 1
            if not math.isnan(m.exercised):
                row[3].append(m.delay_exercised)
        else:
            row[1] += 1
            row[4].append(m.named)
    print(f"\nfaults over the envelope: {n} manoeuvres, a random fault from a random onset in [0, 6] s")
    print(f"{'fault':12s} {'right':>5s} {'wrong':>5s} {'missed':>6s} {'ex50':>6s} {'ex90':>6s}  wrong names")
    for fault, (right, wrong, missed, ex, names) in rows.items():
        print(f"{fault:12s} {right:5d} {wrong:5d} {missed:6d} {_pct(ex, 50):6.2f} {_pct(ex, 90):6.2f}"
              f"  {','.join(sorted(set(names)))}")


TABLE_ONSETS = ((0.0, "start"), (5.0, "5 s"))


def fault_table(stop_time):
    """Each fault at two onsets across the nine paper runs: detection, parking, errors, time."""
    base = {run.name: monitored_run(run, PlantParams(), stop_time=stop_time).summary for run in PAPER_RUNS}
    print("\nfault table (nine paper runs, ideal plant and mocap; in-process = the FMUs bit for bit)")
    print("| fault | onset | named right | detected after [s] (median, max) | parked | final error "
          "of the parked [mm / deg] (max) | time to park vs fault-free [s] (median) | how the others ended |")
    print("|---|---|---|---|---|---|---|---|")
    exp1 = []
    for fault in FAULTS[1:]:
        for onset, label in TABLE_ONSETS:
            right, delays, parked, errs, degs, extra, ends = 0, [], 0, [], [], [], {}
            for run in PAPER_RUNS:
                m = monitored_run(run, PlantParams(fault=fault, fault_time=onset), stop_time=stop_time)
                s = m.summary
                if m.named == fault or (fault == "drive_stuck" and m.named == "drive_off"):
                    right += m.named == fault
                    delays.append(m.delay)
                if s["parked"]:
                    parked += 1
                    errs.append(1000 * s["position_error"])
                    degs.append(abs(s["heading_error_deg"]))
                    extra.append(s["time_to_park"] - base[run.name]["time_to_park"])
                else:
                    key = f"{s['stopped_by']} ({m.named})"
                    ends[key] = ends.get(key, 0) + 1
                if run.name == "exp1":
                    exp1.append((fault, label, m, s))
            d = f"{_pct(delays, 50):.2f}, {max(delays):.2f}" if delays else "-"
            e = f"{max(errs):.1f} / {max(degs):.2f}" if errs else "-"
            x = f"{_pct(extra, 50):+.2f}" if extra else "-"
            others = "; ".join(f"{n} x {k}" for k, n in sorted(ends.items())) or "-"
            print(f"| {fault} | {label} | {right}/9 | {d} | {parked}/9 | {e} | {x} | {others} |")
    print("\nexp1 (fault-free: parks after "
          f"{base['exp1']['time_to_park']:.2f} s, {1000 * base['exp1']['position_error']:.1f} mm)")
    print("| fault | onset | named | detected at [s] | parked | final error [mm / deg] | time to park [s] "
          "| stopped_by |")
    print("|---|---|---|---|---|---|---|---|")
    for fault, label, m, s in exp1:
        when = f"{m.fault_time:.2f}" if m.fault else "-"
        park = f"{s['time_to_park']:.2f}" if s["parked"] else "-"
        print(f"| {fault} | {label} | {m.named} | {when} | {'yes' if s['parked'] else 'no'} | "
              f"{1000 * s['position_error']:.1f} / {s['heading_error_deg']:+.2f} | {park} "
              f"| {s['stopped_by']} |")


def cost():
    """Time the monitor alone on a recorded noisy run's inputs."""
    from mamr_cosim.model import MocapSensor, Plant, SmcController

    run = PAPER_RUNS[0]
    x0, y0, d0 = run.start
    plant = Plant(PlantParams(**SLOW_ACTUATORS), x0, y0, math.radians(d0))
    mocap = MocapSensor(NOISY_MOCAP, x0, y0, math.radians(d0))
    ctrl = SmcController(waypoints=[(x, y, math.radians(d), w) for x, y, d, w in run.waypoints])
    steps = []
    for k in range(1500):
        t = k * 0.01
        pose = mocap.update(t, plant.x, plant.y, plant.theta)
        F, b1, b2 = ctrl.update(t, *pose, 0.01)
        steps.append((t, *pose, F, b1, b2))
        plant.step(F, b1, b2, 0.01)
    best = math.inf
    for _ in range(5):
        mon = FaultMonitor()
        t0 = time.perf_counter()
        for s in steps:
            mon.update(*s)
        best = min(best, time.perf_counter() - t0)
    print(f"\ncost: {1e6 * best / len(steps):.1f} us per FaultMonitor.update "
          f"(best of 5 over {len(steps)} steps of exp1, 10 ms step, noisy mocap)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envelope", type=int, default=200, help="fault-free envelope manoeuvres")
    ap.add_argument("--faulty", type=int, default=120, help="envelope manoeuvres with a fault")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--stop-time", type=float, default=20.0)
    ap.add_argument("--table", action="store_true", help="only the fault table (60 s runs)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    if a.table:
        fault_table(60.0)
        print(f"\n(total {time.perf_counter() - t0:.0f} s)")
        return
    false_alarms(a.envelope, a.seed, a.stop_time)
    detection(a.stop_time)
    faulty_envelope(a.faulty, a.seed, a.stop_time)
    cost()
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
