"""The model package compiled by Cython: the same Python source, three times faster, bit for bit.

``mamr-cosim compile`` runs Cython on the unmodified modules of :mod:`mamr_cosim.model` (and
their augmenting ``.pxd`` files, which make the plant, the sensor, the controller's state parts
and the controller, and the fault monitor's classes extension types with C fields, the
controller's and the monitor's parameter sets dataclasses on bases of C slots, and the
functions of the planner, tracker, supervisor and geometry C functions over them, calling
libm for the ``math`` functions Python's module passes straight to it, ``_libm.pxd``) and
a C compiler on the result, through setuptools' ``build_ext`` (the compiler and flags this
Python was built with, plus ``-ffp-contract=off``: no fused multiply-add, so every
floating-point operation is the one the Python source does, in the same order, and the results
are the pure-Python build's to the last bit; the tests compare whole runs).

The compiled modules never sit beside the sources, where an edited ``.py`` would silently lose
to an older ``.so``.  They go into the per-user cache under a key of the sources' bytes, the
Cython version and the Python version (``compiled/<key>/<package>/``), and an import hook
(:func:`install`) serves them only while that key is the sources' key: after an edit the model
runs as pure Python until it is compiled again.  ``MAMR_COSIM_COMPILED=0`` turns the hook off.

The FMUs bundle the model under their own package name (``mamr_model_<hash>``); Cython names
a module's classes at compile time, so the FMU builder asks for a set compiled under that
name (:func:`compiled_package`) and ships it beside the sources in the FMU.  The standard
library only (Cython and setuptools are imported when compiling).
"""

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

from .cache import cache_dir
from .errors import CompileError  # noqa: F401  (raised here; part of this module's interface)
from .file_memo import remembered

#: environment variable: ``0`` runs the model as pure Python even when a compiled set exists
COMPILED_ENV = "MAMR_COSIM_COMPILED"
#: the package compiled for in-process runs
PACKAGE = "mamr_cosim.model"
#: flags after the compiler's own (gcc/clang spelling; MSVC does not contract by default): no
#: fused multiply-add; -O2 without debug information compiles in half the time of Python's
#: own -O3 -g for the same speed of these modules
EXTRA_COMPILE_ARGS = [] if os.name == "nt" else ["-ffp-contract=off", "-O2", "-g0"]
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


def source_dir():
    """Folder of the model package's sources."""
    return Path(__file__).resolve().parent / "model"


def sources(src=None):
    """The modules that are compiled, by module name (``__init__.py`` stays Python)."""
    src = Path(src) if src is not None else source_dir()
    return {p.stem: p for p in sorted(src.glob("*.py")) if p.name != "__init__.py"}


def cython_version():
    """The installed Cython's version, or None."""
    try:
        from Cython import __version__
    except ImportError:
        return None
    return __version__


def source_key(src=None, package=PACKAGE):
    """Key of a compiled set: the sources' bytes (``.py`` and ``.pxd``), Cython, this Python.

    Bytes rather than syntax trees: a compiled module carries line numbers for its tracebacks.
    """
    src = Path(src) if src is not None else source_dir()
    return remembered(sorted(src.glob("*.py")) + sorted(src.glob("*.pxd")), _key, package)


def _key(files, package):
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(f"{package}\0{cython_version()}\0{SUFFIX}\0{EXTRA_COMPILE_ARGS}".encode())
    return h.hexdigest()[:16]


def compiled_dir(src=None, package=PACKAGE):
    """Where the set compiled from ``src`` under ``package`` is (or would be) kept."""
    return cache_dir() / "compiled" / source_key(src, package) / package.replace(".", "/")


def available(src=None, package=PACKAGE):
    """The compiled modules of the current sources, by module name ({} when not compiled)."""
    folder = compiled_dir(src, package)
    found = {name: folder / f"{name}{SUFFIX}" for name in sources(src)}
    return found if all(p.is_file() for p in found.values()) else {}


def compile_package(src=None, package=PACKAGE, jobs=None):
    """Compile the modules of ``src`` as ``package``; return the folder of the ``.so`` files.

    Nothing is compiled when the set exists.  The set is built in a scratch folder and
    renamed into the cache in one step, so a run never sees half of it.

    Raises
    ------
    CompileError
        Without Cython, or when Cython or the C compiler fails.
    """
    src = Path(src) if src is not None else source_dir()
    dest = compiled_dir(src, package)
    if available(src, package):
        return dest
    if cython_version() is None:
        raise CompileError("compiling the model needs Cython: pip install 'mamr-cosim[fast]'")
    dest.parent.mkdir(parents=True, exist_ok=True)
    modules = sources(src)              # read once: the set is of one state of the folder
    with tempfile.TemporaryDirectory(prefix="mamr_compile_", dir=dest.parent) as tmp:
        tmp = Path(tmp)
        pkg = tmp / "src" / package.replace(".", "/")
        pkg.mkdir(parents=True)
        for part in range(1, package.count(".") + 1):        # packages above it, for the names
            (tmp / "src" / "/".join(package.split(".")[:part]) / "__init__.py").touch()
        for p in sorted(src.glob("*.py")) + sorted(src.glob("*.pxd")):
            shutil.copy2(p, pkg / p.name)
        _build(tmp, package, sorted(modules), jobs or os.cpu_count() or 1)
        built = tmp / "lib" / package.replace(".", "/")
        missing = [m for m in modules if not (built / f"{m}{SUFFIX}").is_file()]
        if missing:
            raise CompileError(f"the compiler left out {', '.join(missing)}")
        out = tmp / "out"
        out.mkdir()
        for m in modules:
            shutil.copy2(built / f"{m}{SUFFIX}", out / f"{m}{SUFFIX}")
        try:
            out.rename(dest)
        except OSError:
            if not available(src, package):      # not another process that got there first
                raise
    return dest


#: what the child process runs: Cython on the scratch copy, then setuptools' build_ext
_BUILD_SCRIPT = """
import json, sys
from Cython.Build import cythonize
from setuptools import Extension, setup
package, modules, flags, jobs = json.loads(sys.argv[1])
folder = "src/" + package.replace(".", "/")
exts = [Extension(f"{package}.{m}", [f"{folder}/{m}.py"], extra_compile_args=flags) for m in modules]
setup(name="compiled", ext_modules=cythonize(exts, language_level=3, nthreads=jobs, quiet=True),
      script_args=["-q", "build_ext", "--build-lib", "lib", "--build-temp", "build", "-j", str(jobs)])
"""


def _build(tmp, package, modules, jobs):
    """Cython and setuptools' build_ext on the scratch copy, in a child process (setuptools and
    the compiler write to stdout and may exit)."""
    import json
    import subprocess

    args = json.dumps([package, modules, EXTRA_COMPILE_ARGS, jobs])
    run = subprocess.run([sys.executable, "-c", _BUILD_SCRIPT, args], cwd=tmp, capture_output=True, text=True)
    if run.returncode != 0:
        log = Path(tmp).parent / "last-failure.log"
        log.write_text(run.stdout + run.stderr)
        last = ((run.stderr or run.stdout).strip().splitlines() or ["(no output)"])[-1]
        raise CompileError(f"compiling the model failed: {last} (the whole output: {log})")


def for_fmu(src, package):
    """The compiled modules an FMU bundling ``src`` as ``package`` ships, by name ({}: pure Python).

    An FMU carries compiled modules when the in-process model is compiled for the same sources
    (``mamr-cosim compile`` was run) and the hook is not turned off; the set under the FMU's
    package name is compiled here when ``mamr-cosim compile`` did not already (a failure is a
    :class:`CompileError`: ``MAMR_COSIM_COMPILED=0`` builds Python FMUs instead).
    """
    if not enabled() or not available(src):
        return {}
    folder = compile_package(src, package)
    return {name: folder / f"{name}{SUFFIX}" for name in sources(src)}


def enabled():
    """Whether the import hook may serve compiled modules (``MAMR_COSIM_COMPILED`` is not ``0``)."""
    return os.environ.get(COMPILED_ENV, "1").strip() not in ("0", "false", "no", "off")


class _CompiledFinder(importlib.abc.MetaPathFinder):
    """Finds ``mamr_cosim.model.<module>`` in the compiled set of the current sources."""

    def __init__(self, modules):
        self.modules = modules

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.rpartition(".")
        so = self.modules.get(name) if package == PACKAGE else None
        if so is None:
            return None
        loader = importlib.machinery.ExtensionFileLoader(fullname, str(so))
        return importlib.util.spec_from_file_location(fullname, so, loader=loader)


def install():
    """Serve the compiled model modules when they match the sources; return their folder or None.

    Called by ``mamr_cosim/__init__.py`` before any model module is imported; a no-op when
    already installed, turned off, or not compiled for these sources.
    """
    for finder in sys.meta_path:
        if isinstance(finder, _CompiledFinder):
            return next(iter(finder.modules.values())).parent
    if not enabled():
        return None
    try:
        modules = available()
    except OSError:
        return None
    if not modules:
        return None
    sys.meta_path.insert(0, _CompiledFinder(modules))
    return next(iter(modules.values())).parent


def active():
    """``"compiled"`` when the model modules imported so far came from the compiled set, else
    ``"python"`` (what the benchmarks report)."""
    mod = sys.modules.get(f"{PACKAGE}.plant")
    if mod is None:
        return "compiled" if any(isinstance(f, _CompiledFinder) for f in sys.meta_path) else "python"
    return "compiled" if str(getattr(mod, "__file__", "")).endswith(SUFFIX) else "python"

