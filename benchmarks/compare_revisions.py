"""Run a benchmark script of this checkout and of an earlier git revision side by side.

    python benchmarks/compare_revisions.py REV [--rounds 3] [--script bench_cosim.py] [--same-script]
                                               [-- ARGS...]

The revision is extracted with ``git archive`` into a temporary folder and run from there
with ``PYTHONPATH`` set to it (an old layout that mapped ``fmu_src`` to
``mamr_cosim._fmu_src`` gets that mapping as a symlink).  The two versions' runs alternate
round by round, so both see the same machine load; every round's output is printed, then
the lines that carry numbers, old and new one above the other.  ``--same-script`` runs this
checkout's copy of the script against both trees (for a benchmark the old revision did not
have; the script must take the package from ``PYTHONPATH``).
"""

import argparse
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"-?\d+\.\d+")


def extract(rev, dest):
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        tar.extractall(dest, filter="data")
    old = dest / "mamr_cosim" / "_fmu_src"
    if "mamr_cosim._fmu_src" in (dest / "pyproject.toml").read_text() and not old.exists():
        old.symlink_to(dest / "fmu_src", target_is_directory=True)
    return dest


def run(tree, script, args, script_tree=None):
    env = dict(os.environ, PYTHONPATH=str(tree))
    path = (script_tree or tree) / "benchmarks" / script
    out = subprocess.run([sys.executable, str(path), *args], cwd=tree, env=env, capture_output=True,
                         text=True)
    if out.returncode != 0:
        raise SystemExit(f"{script} failed in {tree}:\n{out.stderr[-2000:]}")
    return out.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="git revision to compare with (e.g. a commit before a change)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--script", default="bench_cosim.py")
    ap.add_argument("--same-script", action="store_true",
                    help="run this checkout's copy of the script against both trees")
    # what follows "--" is the script's: split it off first (argparse would have ended the
    # positionals at the revision and refused "--python" and the like)
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    a.args = argv[cut + 1:]
    with tempfile.TemporaryDirectory() as tmp:
        old = extract(a.rev, Path(tmp) / "old")
        outputs = {a.rev: [], "now": []}
        for i in range(a.rounds):
            pair = ((a.rev, old), ("now", ROOT))
            for label, tree in (pair if i % 2 == 0 else pair[::-1]):
                text = run(tree, a.script, a.args, ROOT if a.same_script else None)
                outputs[label].append(text)
                print(f"--- round {i + 1}, {label}\n{text}", flush=True)
    print(f"=== side by side ({a.script}, {a.rounds} rounds each; every round's lines with numbers)")
    for k in range(a.rounds):
        old_lines = [ln for ln in outputs[a.rev][k].splitlines() if NUMBER.search(ln)]
        new_lines = [ln for ln in outputs["now"][k].splitlines() if NUMBER.search(ln)]
        for o, n in zip(old_lines, new_lines, strict=False):
            print(f"{a.rev[:10]:>10s} | {o}\n{'now':>10s} | {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
