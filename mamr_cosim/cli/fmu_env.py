"""``mamr-cosim fmu-env``: the shell lines a non-Python FMI host needs to run the FMUs."""


def add_parser(sub):
    """The ``fmu-env`` subcommand."""
    fe = sub.add_parser("fmu-env", help="print the shell lines a non-Python FMI host needs to run the FMUs")
    fe.set_defaults(func=cmd_fmu_env)


def cmd_fmu_env(args):
    """Print the lines."""
    from ..fmu.env import export_lines

    print("\n".join(export_lines()))
    return 0
