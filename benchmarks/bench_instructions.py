"""Instructions one in-process exp1 run costs, counted by valgrind: a measure that machine load does not move.

    python benchmarks/bench_instructions.py [--runs 3] [--python]

Runs the paper's first experiment in process (10 ms communication, 1 ms substep, the model
build that is there: compiled after ``mamr-cosim compile``, else the Python sources) under
``valgrind --tool=callgrind``, once with one run and once with ``1 + RUNS`` runs, and prints
the difference divided by ``RUNS``: the instructions of one run with the imports and the
first run's warm-up taken out (the recording to CSV and the summary included). Repeated
counts agree to about a million instructions. ``--python`` runs the Python build
(``MAMR_COSIM_COMPILED=0``). Needs valgrind (``apt-get install valgrind``); with
``compare_revisions.py --same-script --script bench_instructions.py`` it counts an earlier
revision beside this checkout.
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the runs, in one process: the first (warm-up) and then ``sys.argv[1]`` more
RUNS = r"""
import sys, tempfile
from pathlib import Path
try:
    from mamr_cosim.parking.run import run_scenario
    from mamr_cosim.parking.scenarios import SCENARIOS
    from mamr_cosim.parking.system import SystemDescription
except ImportError:                                     # a revision before the parking layer
    from mamr_cosim.runner import run_scenario
    from mamr_cosim.scenarios import SCENARIOS
    from mamr_cosim.system import SystemDescription
run, system = SCENARIOS["exp1"].runs[0], SystemDescription(plant="model", controller="model")
with tempfile.TemporaryDirectory() as tmp:
    for k in range(1 + int(sys.argv[1])):
        run_scenario(run, system, Path(tmp) / "run")
try:
    from mamr_cosim.compiled import active
    print(active())
except ImportError:                                     # a revision before the compiled build
    print("python")
"""


def instructions(extra_runs, env):
    """Instructions valgrind counts for the warm-up run and ``extra_runs`` more, and the build."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/out",
                               sys.executable, "-c", RUNS, str(extra_runs)],
                              env=env, cwd=tmp, capture_output=True, text=True, check=False)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or not found:
        sys.exit(f"valgrind failed: {done.stderr.strip().splitlines()[-1:] or done.returncode}")
    return int(found.group(1)), done.stdout.split()[-1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs counted after the warm-up (default 3)")
    parser.add_argument("--python", action="store_true", help="the Python build (MAMR_COSIM_COMPILED=0)")
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("valgrind is not installed (apt-get install valgrind)")
    # the package of PYTHONPATH (compare_revisions.py sets it), else this checkout's
    env = dict(os.environ, PYTHONPATH=os.environ.get("PYTHONPATH") or str(ROOT),
               **({"MAMR_COSIM_COMPILED": "0"} if args.python else {}))
    (base, build), (more, _) = instructions(0, env), instructions(args.runs, env)
    print(f"exp1 in-process, {build} model build: {(more - base) / args.runs / 1e6:.1f} M instructions "
          f"per run ({args.runs} runs after a warm-up)")


if __name__ == "__main__":
    main()
