"""Command line: ``mamr-cosim run | identify | scenarios | sweep | plot | verify | ...``.

One module per command (:mod:`mamr_cosim.cli.run`, :mod:`~mamr_cosim.cli.identify`, ...), the
options several share in :mod:`mamr_cosim.cli.options`.  A command calls the parking layer
(:mod:`mamr_cosim.parking`) or a study, never the Python API module.

Exit statuses: 0 done (``run``: every run parked; ``verify``: every case passed);
1 ``run``: a run did not park, ``verify``: a case failed; 2 bad input or a failed run,
said in one line on stderr (``MAMR_COSIM_DEBUG=1`` shows the traceback instead);
130 interrupted (Ctrl-C).  Only errors a user can cause become one line: a bug in
this package still ends in a traceback.
"""

import argparse
import os
import sys

# little at import (errors.py is two classes): a Ctrl-C during start-up must land in main()
from ..errors import ConfigError, CosimError
from .run import summary_line as _summary_line  # noqa: F401 - the line ``run`` prints, under its old name

EXIT_NOT_PARKED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: options whose value is a pose, which may start with a minus sign
POSE_OPTIONS = ("--start", "--target", "--via")


class CliError(Exception):
    """A user error to report in one line."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and a pointer to ``--help`` (a :class:`CliError`).

    Its subcommands' parsers are of this class too (argparse makes them of the parent's).
    """

    def error(self, message):
        """Raise the error as a :class:`CliError`: the message, then where the usage is."""
        raise CliError(f"{message} (see '{self.prog} --help')")


def build_parser():
    """The argument parser: one subcommand per module of this package (and of hil, calibrate)."""
    from . import compile, export_ssp, fmu_env, identify, optimal, plot, run, scenarios, sweep, verify

    parser = OneLineParser(prog="mamr-cosim", description=(
        "Co-simulate sliding mode parking control of the MAMR through FMI 2.0 FMUs."))
    sub = parser.add_subparsers(dest="command", required=True)
    for command in (run, identify, scenarios, sweep, export_ssp, fmu_env):
        command.add_parser(sub)

    from ..hil.cli import add_mocap_parsers, add_virtual_robot_parser
    add_virtual_robot_parser(sub)
    from ..hil.pil_cli import add_pil_parser
    add_pil_parser(sub)
    add_mocap_parsers(sub)

    from ..calibrate import add_calibrate_parser  # issue 13: calibration from logged runs
    add_calibrate_parser(sub)

    for command in (plot, verify, optimal, compile):
        command.add_parser(sub)
    return parser


def _join_pose_values(argv):
    """``--target -1,0.5,0`` -> ``--target=-1,0.5,0`` (argparse takes a leading minus for an option)."""
    out = []
    it = iter(argv)
    for item in it:
        if item in POSE_OPTIONS:
            value = next(it, None)
            out.append(item if value is None else f"{item}={value}")
        else:
            out.append(item)
    return out


def console_main():
    """The ``mamr-cosim`` console script and ``python -m mamr_cosim.cli``: :func:`main`, then ``os._exit``.

    The process ends with ``os._exit`` once the command has returned and its output is flushed:
    pythonfmu's library (C++, never unloaded by glibc) can abort a Python host at its very exit
    with "corrupted double-linked list" after every FMU was freed and every result written
    (README, "Known defect"); the test suite ends the same way (tests/conftest.py).  The status
    is :func:`main`'s (0 for None, 1 for anything that is not an int).
    """
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe or stream: nothing more can be said
            pass
    os._exit(0 if code is None else code if isinstance(code, int) else 1)


def main(argv=None):
    """Run one command line (default ``sys.argv[1:]``); return its exit status (see the module's)."""
    debug = bool(os.environ.get("MAMR_COSIM_DEBUG"))
    try:
        return _main(argv, debug)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"mamr-cosim: interrupted{_where_records_are()}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv, debug):
    from ..cosim import interrupt
    from ..model import ParameterError

    try:
        args = build_parser().parse_args(_join_pose_values(sys.argv[1:] if argv is None else argv))
        if getattr(args, "defer_ctrl_c", False):
            with interrupt.deferred():
                return args.func(args)
        return args.func(args)
    except (ConfigError, CosimError, CliError, ParameterError, OSError) as exc:
        if debug:
            raise
        print(f"mamr-cosim: error: {error_text(exc)}", file=sys.stderr)
        return EXIT_USAGE


def error_text(exc):
    """The one line for a user error: its message on one line; an OS error as ``PATH: what``.

    No ``[Errno N]``: a folder that cannot be read says so with its path.

    Parameters
    ----------
    exc : Exception

    Returns
    -------
    str
    """
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        what = {PermissionError: "cannot be read or written (permission denied)"}.get(type(exc), exc.strerror)
        return " ".join(f"{exc.filename}: {what}".split())
    return " ".join(str(exc).split()) or type(exc).__name__


def _where_records_are():
    from ..parking.run import last_run_dir

    run_dir = last_run_dir()
    if run_dir is not None and (run_dir / "trajectory.csv").exists():
        return f"; what was computed is in {run_dir}"
    return ""


