"""HIL link benchmark: loop period jitter and command-to-telemetry latency over a pseudo-terminal.

Starts ``mamr-cosim virtual-robot`` (its own process, as the robot would be), connects the
serial adapter to the pty it prints, and steps it at 100 Hz for 30 s of wall clock with the
brakes on (the robot stays put), exactly as the master would.  Prints the figures; not a test.

    python benchmarks/bench_hil.py [--seconds 30] [--rate 100]
"""

import argparse
import json
import os
import select
import subprocess
import sys
import tempfile
import time

from mamr_cosim.hil import SerialPlantUnit


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=100.0, help="communication rate [Hz]")
    args = ap.parse_args(argv)
    h = 1.0 / args.rate
    proc = subprocess.Popen([sys.executable, "-m", "mamr_cosim.cli", "virtual-robot"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 20)
        if not ready:
            raise SystemExit("virtual-robot printed no port path")
        port = proc.stdout.readline().strip()
        with tempfile.TemporaryDirectory() as tmp:
            unit = SerialPlantUnit(port, log_path=os.path.join(tmp, "frames.log"))
            unit.start(0.0, {"period": h})
            unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
            n = round(args.seconds / h)
            t0 = time.perf_counter()
            try:
                for k in range(n):
                    unit.set_inputs([0.0, 1, 1])
                    unit.do_step(k * h, h)
                    unit.get_outputs()
            finally:
                wall = time.perf_counter() - t0
                unit.stop()
            stats = unit.link_stats()
    finally:
        proc.terminate()
        proc.wait(5)
    load = os.getloadavg()
    print(f"HIL link over a pty at {args.rate:g} Hz for {wall:.1f} s ({stats['steps']} steps), "
          f"load average {load[0]:.2f}")
    print(f"  period jitter |T_k - h|: p50 {stats['jitter_p50_ms']:.3f} ms, "
          f"p99 {stats['jitter_p99_ms']:.3f} ms, "
          f"max {stats['jitter_max_ms']:.3f} ms; deadline misses {stats['deadline_misses']}")
    print(f"  command-to-telemetry latency: p50 {stats['latency_p50_ms']:.3f} ms, "
          f"p99 {stats['latency_p99_ms']:.3f} ms, max {stats['latency_max_ms']:.3f} ms")
    print(f"  frames tx {stats['frames_tx']} rx {stats['frames_rx']}, bad {stats['bad_frames']}, "
          f"resends {stats['resends']}, stale samples {stats['stale_samples']}")
    keys = ("jitter_p50_ms", "jitter_p99_ms", "jitter_max_ms", "latency_p50_ms", "latency_p99_ms",
            "latency_max_ms", "deadline_misses", "steps")
    print(json.dumps({k: stats[k] for k in keys}))


if __name__ == "__main__":
    main()
