"""Build MamrPlant.fmu, SmcController.fmu and MocapSensor.fmu: ``python build_fmu.py [--out DIR]``.

Without ``--out`` they go to the per-user cache that ``mamr-cosim run`` reads
(:func:`mamr_cosim.fmu.build.default_fmu_dir`).
"""

import argparse
import sys

from mamr_cosim.fmu.build import FmuBuildError, build_all, default_fmu_dir


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=None, help=f"output folder (default the per-user cache, now "
                                                      f"{default_fmu_dir()})")
    args = parser.parse_args(argv)
    try:
        paths = build_all(args.out)
    except FmuBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for name, path in paths.items():
        print(f"{name}: {path} (fmpy validate_fmu: 0 problems)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
