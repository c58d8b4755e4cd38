"""Coverage of the calibration's 95 % intervals on the virtual robot, over many seeds.

    python benchmarks/calibrate_coverage.py [--seeds 11-30] [--keep DIR]

Per seed, the Must-show of issue 13 end to end: a ``mamr-cosim virtual-robot`` with
mu_k = 0.55, mu_s = 0.74, I = 0.065 and 1 mm / 0.3 deg of pose noise from that seed, the
``identify`` scenario over its port (real time, about 30 s), then ``calibrate --fit
mu_k,mu_s,I`` on the run folder. Printed per seed and parameter: the fitted value, its error
in standard deviations, whether the 95 % interval covers the truth; at the end the
fraction covered per parameter and of all three at once (about 0.95^3 = 86 % when the
intervals are right), and the largest |z|. A real-time run is not repeatable, which is why
this is measured here over seeds rather than asserted on one run in the tests.
"""

import argparse
import json
import select
import subprocess
import sys
import tempfile
from pathlib import Path

TRUTH = {"mu_k": 0.55, "mu_s": 0.74, "I": 0.065}
CLI = [sys.executable, "-m", "mamr_cosim.cli"]
TOLERANT = ["--set", "plant.watchdog=1.0", "--set", "plant.link_timeout=2",
            "--set", "plant.resend_interval=0.01"]


def one_seed(seed, folder):
    """The identify run and its calibration report (a dict) for one noise seed; None if the run failed."""
    sets = [a for k, v in TRUTH.items() for a in ("--set", f"{k}={v}")]
    proc = subprocess.Popen([*CLI, "virtual-robot", *sets, "--pose-noise", "0.001", "--heading-noise", "0.3",
                             "--seed", str(seed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        select.select([proc.stdout], [], [], 30)
        port = proc.stdout.readline().strip()
        for _ in range(3):
            r = subprocess.run([*CLI, "run", "identify", "--plant", port, "--out", str(folder), "--json",
                                *TOLERANT], capture_output=True, text=True)
            if r.returncode == 0:
                break
        else:
            return None
    finally:
        proc.terminate()
        proc.communicate(timeout=10)
    c = subprocess.run([*CLI, "calibrate", str(folder / "identify"), "--fit", ",".join(TRUTH), "--json"],
                       capture_output=True, text=True)
    return json.loads(c.stdout) if c.returncode == 0 else {"error": c.stderr.strip()}


def seed_range(text):
    a, _, b = text.partition("-")
    return range(int(a), int(b or a) + 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="11-30", help="noise seeds, A-B (default 11-30)")
    ap.add_argument("--keep", type=Path, help="keep the run folders here")
    args = ap.parse_args()
    covered = {n: 0 for n in TRUTH}
    all_three, done, worst = 0, 0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or Path(tmp)
        for seed in seed_range(args.seeds):
            report = one_seed(seed, base / f"seed{seed}")
            if report is None or "error" in report:
                print(f"seed {seed}: {'run failed' if report is None else report['error']}", flush=True)
                continue
            done += 1
            inside = 0
            for p in report["parameters"]:
                truth = TRUTH[p["name"]]
                lo, hi = p["ci95"]
                z = (p["value"] - truth) / p["std"]
                ok = lo <= truth <= hi
                covered[p["name"]] += ok
                inside += ok
                worst = max(worst, abs(z))
                print(f"seed {seed}  {p['name']:5s} {p['value']:.5f}  z {z:+6.2f}  {'in' if ok else 'OUT'}",
                      flush=True)
            all_three += inside == len(TRUTH)
    if done:
        print(f"{done} runs; covered: " + ", ".join(f"{n} {100 * c / done:.0f} %" for n, c in covered.items())
              + f"; all three {100 * all_three / done:.0f} %; largest |z| {worst:.2f}")


if __name__ == "__main__":
    main()
