"""``mamr-cosim verify``: every named scenario against the reference trajectories."""

from . import options


def add_parser(sub):
    """The ``verify`` subcommand."""
    ve = sub.add_parser("verify", help="run every named scenario and compare with the reference trajectories")
    ve.add_argument("--reference", metavar="DIR",
                    help="folder of the reference CSVs and manifest.json (default: the paper runs' "
                         "references shipped with the package: tests/reference of a checkout, or the "
                         "installed copy)")
    ve.add_argument("--update", action="store_true", help="rewrite the references and say what changed")
    ve.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML")
    options.add_fmu_dir_option(ve)
    options.add_parameter_options(ve)
    ve.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter for every run, e.g. controller.Kp=20 (repeatable)")
    ve.set_defaults(func=cmd_verify, defer_ctrl_c=True)


def cmd_verify(args):
    """Run the check (:func:`mamr_cosim.verify.cmd_verify`)."""
    from ..verify import cmd_verify as verify

    return verify(args, options.settings(args))
