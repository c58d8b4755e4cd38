"""``mamr-cosim compile``: the model compiled by Cython for faster runs, with the same results."""


def add_parser(sub):
    """The ``compile`` subcommand."""
    cp = sub.add_parser("compile", help="compile the model with Cython (same results, faster runs and FMUs)",
                        description=(
                            "Compile the model package with Cython into the per-user cache: in-process "
                            "runs, sweeps and FMUs built afterwards use it while the sources are "
                            "unchanged (results identical to the last bit; MAMR_COSIM_COMPILED=0 turns "
                            "it off). Needs Cython (pip install 'mamr-cosim[fast]') and a C compiler."))
    cp.add_argument("--status", action="store_true", help="only say whether the model is compiled")
    cp.add_argument("--jobs", type=int, default=None, help="compiler processes (default: one per core)")
    cp.set_defaults(func=cmd_compile)


def cmd_compile(args):
    """Compile the in-process set and the FMUs' set of the current sources (or report them)."""
    import time

    from .. import compiled
    from ..fmu.build import model_hash
    from . import CliError

    fmu_package = f"mamr_model_{model_hash()}"
    if args.status:
        for package in (compiled.PACKAGE, fmu_package):
            state = "compiled" if compiled.available(package=package) else "not compiled"
            print(f"{package}: {state} ({compiled.compiled_dir(package=package)})")
        if not compiled.enabled():
            print(f"{compiled.COMPILED_ENV}=0: runs use the Python sources")
        return 0
    if args.jobs is not None and args.jobs < 1:
        raise CliError(f"--jobs must be at least 1 (got {args.jobs})")
    for package, use in ((compiled.PACKAGE, "in-process runs and sweeps"), (fmu_package, "the FMUs")):
        t0 = time.perf_counter()
        done = compiled.available(package=package)
        print(f"compiling {package} for {use} ..." if not done else f"{package}: already compiled",
              flush=True)
        try:
            folder = compiled.compile_package(package=package, jobs=args.jobs)
        except compiled.CompileError as exc:
            raise CliError(str(exc)) from None
        if not done:
            print(f"  {time.perf_counter() - t0:.0f} s: {folder}")
    return 0
