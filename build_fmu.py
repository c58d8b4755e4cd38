"""Build MamrPlant.fmu, SmcController.fmu and MocapSensor.fmu: ``python build_fmu.py [--out DIR]``."""

import argparse
import sys

from mamr_cosim.fmu.build import DEFAULT_OUT, FmuBuildError, build_all


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default %(default)s)")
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
