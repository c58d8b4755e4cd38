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
    ve.add_argument("--docs", nargs="?", const=".", metavar="ROOT",
                    help="instead: check the run results quoted in ROOT's README.md and docs/*.md "
                         "(marked <!-- run:... -->) against fresh in-process runs (ROOT default .)")
    options.add_fmu_dir_option(ve)
    options.add_parameter_options(ve)
    ve.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter for every run, e.g. controller.Kp=20 (repeatable)")
    ve.set_defaults(func=cmd_verify, defer_ctrl_c=True)


def cmd_verify(args):
    """Run the check (:func:`mamr_cosim.verify.cmd_verify`)."""
    if args.docs is not None:
        return cmd_verify_docs(args)
    from ..verify import cmd_verify as verify

    return verify(args, options.settings(args))


def cmd_verify_docs(args):
    """``verify --docs``: the docs' quoted run results against fresh runs; 0 when all match, else 1."""
    from ..doc_numbers import check_docs, format_docs_report
    from ..errors import ConfigError

    given = [name for name, on in (("--update", args.update), ("--junit", args.junit), ("--set", args.set),
                                   ("--params", args.params)) if on]
    if given:
        raise ConfigError(f"verify --docs takes no {', '.join(given)} "
                          "(the docs' runs name their own settings)")
    report = check_docs(args.docs)
    print(format_docs_report(report), flush=True)
    return 0 if report.passed else 1
