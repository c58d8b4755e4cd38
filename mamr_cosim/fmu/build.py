"""Pack the pythonfmu wrappers and the model package into FMI 2.0 co-simulation FMUs.

Each FMU carries its own copy of ``mamr_cosim.model`` under a name that includes
a hash of the model code (``mamr_model_<hash>``), and its slave module is named
the same way, so FMUs built from different model versions can share a process.
pythonfmu's model description is then completed (units, display units, output
dependencies, initial unknowns, default experiment, version) and checked with
fmpy's ``validate_fmu``.

On Linux with gcc, ``binaries/linux64/<modelIdentifier>.so`` is a small C shim
(``fmu_src/fmi2_error_shim.c``) in front of pythonfmu's library, which ships beside it as
``<modelIdentifier>_pythonfmu.so``: a call during which the slave logged an error returns
fmi2Error (pythonfmu alone returns fmi2Discard or fmi2OK).  The shim also loads the Python
runtime (globally) before pythonfmu's library, which is not linked to libpython: from
``$MAMR_COSIM_LIBPYTHON``, else the libpython this build ran on, else the loader's search for
its soname; so a C host started with an empty environment loads the FMU with no set-up.
Without gcc, and always for the Windows binary, the FMU carries pythonfmu's library alone
(then a host needs ``mamr-cosim fmu-env``).
"""

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from importlib import metadata, resources
from pathlib import Path

from .. import compiled
from ..cache import cache_dir
from ..defaults import STEP, STOP_TIME
from ..errors import ConfigError, CosimError
from ..file_memo import remembered
from .code_hash import code_digest

MODEL_PACKAGE = "mamr_cosim.model"
SLAVE_BASE = "fmu_src.slave_base"

# FMU name -> wrapper module in fmu_src
FMUS = {"MamrPlant": "mamr_plant", "SmcController": "smc_controller", "MocapSensor": "mocap_sensor"}
# unit name in a system -> the FMU that fills it by default
ROLES = {"plant": "MamrPlant", "controller": "SmcController", "sensor": "MocapSensor"}

_BASE_UNITS = {
    "m": {"m": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
    "m/s2": {"m": 1, "s": -2}, "s": {"s": 1}, "1/s": {"s": -1}, "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "N.s/rad": {"kg": 1, "m": 1, "s": -1, "rad": -1}, "Hz": {"s": -1},
}
_DEG_PER_RAD = 57.29577951308232
_DISPLAY_UNITS = {"rad": "deg", "rad/s": "deg/s"}


class FmuBuildError(CosimError):
    """An FMU could not be built or does not pass validation."""


def source_dir():
    """Folder of the pythonfmu wrappers (``fmu_src/``)."""
    return Path(str(resources.files("fmu_src")))


def shim_source():
    """C source of the shim that turns a logged error into fmi2Error (Linux binaries)."""
    return source_dir() / "fmi2_error_shim.c"


def model_dir():
    """Folder of the model package that the FMUs bundle."""
    return Path(__file__).resolve().parent.parent / "model"


def source_files(model_root=None):
    """Every file an FMU is built from (for staleness checks; :func:`model_hash` reads the Python ones)."""
    here = Path(__file__).resolve()
    shim = sorted(source_dir().glob("*.c"))
    return hashed_files(model_root) + shim + [here, here.with_name("code_hash.py"),
                                              Path(compiled.__file__)]


def hashed_files(model_root=None):
    """The Python files whose code :func:`model_hash` names: the model package and the wrappers."""
    root = Path(model_root) if model_root is not None else model_dir()
    return sorted(root.glob("*.py")) + sorted(source_dir().glob("*.py"))


def model_hash(model_root=None):
    """Short hash of the model and wrapper code: names the physics a result came from.

    It is the first 12 hex digits of :func:`~mamr_cosim.fmu.code_hash.code_digest` over
    :func:`hashed_files`: the syntax trees of the model package and the FMU wrappers, so a
    comment, a docstring or a reformatted line does not change it, and neither does this
    build script or the C shim (they change how an FMU is packed and which status a call
    returns, not a number it computes).  It therefore is no cache key for built FMUs: their
    staleness is judged on every file of :func:`source_files`.

    ``model_root`` is another copy of the model package to hash instead of the installed one.
    """
    return code_digest(hashed_files(model_root))[:12]


def package_version():
    """Installed version of mamr-cosim."""
    try:
        return metadata.version("mamr-cosim")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def packer_digest():
    """Short hash of the bytes of what packs an FMU but is not in :func:`model_hash`.

    The build script, the model-hash code and the C shim: a change to them changes the FMU
    (its files, the status a call returns) without changing the model hash.
    """
    return remembered(source_files()[len(hashed_files()):], _bytes_digest)


def _bytes_digest(files):
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:8]


def default_fmu_dir(model_root=None):
    """Where the FMUs are built when no folder is given: the per-user cache, keyed by the model hash.

    ``<cache>/fmus/<model hash>-<packer digest>-py<major><minor>`` (:func:`mamr_cosim.cache.cache_dir`:
    ``$MAMR_COSIM_CACHE``, else ``$XDG_CACHE_HOME/mamr-cosim``, else ``~/.cache/mamr-cosim``); the
    packer digest (:func:`packer_digest`) because the model hash leaves out the build script and
    the shim, the Python version because the shim records the libpython it was built with.
    Never the current folder.

    Parameters
    ----------
    model_root : path, optional
        Another copy of the model package (a variant), keyed by its own hash (default the
        installed one).

    Returns
    -------
    Path
        The folder (not created here).
    """
    py = f"py{sys.version_info.major}{sys.version_info.minor}"
    root = Path(model_root) if model_root is not None else model_dir()
    # FMUs that bundle the compiled model: keyed by its sources too (a .pxd is in no model hash)
    built = ""
    if compiled.enabled() and compiled.available(root):
        built = f"-compiled-{compiled.source_key(root)[:8]}"
    return cache_dir() / "fmus" / f"{model_hash(model_root)}-{packer_digest()}-{py}{built}"


def fmu_dir_or_default(out_dir, model_root=None):
    """``out_dir`` as a Path, or :func:`default_fmu_dir` (of ``model_root``) when it is None."""
    return default_fmu_dir(model_root) if out_dir is None else Path(out_dir)


def fmu_paths(out_dir=None):
    """Paths of the FMUs in ``out_dir`` (default :func:`default_fmu_dir`), by FMU name."""
    out_dir = fmu_dir_or_default(out_dir)
    return {name: out_dir / f"{name}.fmu" for name in FMUS}


def fmus_stale(out_dir=None):
    """True when an FMU is missing, or, in a folder given (not the cache), older than one of its sources.

    The cache's folder is named after the hash of every source, so there a file that exists is
    up to date (a reinstall, which renews the sources' times, rebuilds nothing).
    """
    paths = fmu_paths(out_dir).values()
    if out_dir is None or Path(out_dir).resolve() == default_fmu_dir().resolve():
        return not all(p.exists() for p in paths)
    newest = max(f.stat().st_mtime for f in source_files())
    return any(not p.exists() or p.stat().st_mtime < newest for p in paths)


def _stage(name, workdir, digest, model_root):
    """Copy wrapper, slave base and model package under version-unique module names."""
    package = f"mamr_model_{digest}"
    pkg_dir = workdir / package
    pkg_dir.mkdir()
    for f in Path(model_root).glob("*.py"):
        shutil.copy2(f, pkg_dir / f.name)
    # the model compiled under the FMU's package name, beside its sources (mamr_cosim.compiled)
    for f in compiled.for_fmu(model_root, package).values():
        shutil.copy2(f, pkg_dir / f.name)
    base = workdir / f"mamr_slave_base_{digest}.py"
    shutil.copy2(source_dir() / "slave_base.py", base)
    wrapper = (source_dir() / f"{FMUS[name]}.py").read_text()
    for module in (MODEL_PACKAGE, SLAVE_BASE):
        if module not in wrapper:
            raise FmuBuildError(f"{FMUS[name]}.py does not import {module}")
    script = workdir / f"{FMUS[name]}_{digest}.py"
    script.write_text(wrapper.replace(SLAVE_BASE, base.stem).replace(MODEL_PACKAGE, package))
    return script, [pkg_dir, base]


def _unit_definitions(used):
    node = ET.Element("UnitDefinitions")
    for unit in sorted(used):
        u = ET.SubElement(node, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in _BASE_UNITS[unit].items()})
        if unit in _DISPLAY_UNITS:
            ET.SubElement(u, "DisplayUnit", name=_DISPLAY_UNITS[unit], factor=repr(_DEG_PER_RAD))
    return node


def complete_model_description(xml_text, units, initial_dependencies, version, stop_time=STOP_TIME,
                               step_size=STEP):
    """Add what pythonfmu leaves out of a model description; return the new XML bytes.

    Parameters
    ----------
    xml_text : bytes
        modelDescription.xml as pythonfmu wrote it.
    units : dict
        Variable name -> unit string (a key of the unit table; "" for none).
    initial_dependencies : dict
        Output name -> names of the parameters its initial value depends on.
    version : str
        Version string stored in the ``version`` attribute.
    """
    root = ET.fromstring(xml_text)
    root.set("version", version)
    variables = root.find("ModelVariables")
    index = {}
    used = set()
    for i, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = i
        real = sv.find("Real")
        unit = units.get(name, "")
        if real is not None and unit:
            if unit not in _BASE_UNITS:
                raise FmuBuildError(f"variable {name}: unit {unit!r} is not in the unit table")
            used.add(unit)
            real.set("unit", unit)
            if unit in _DISPLAY_UNITS:
                real.set("displayUnit", _DISPLAY_UNITS[unit])
    for old in ("UnitDefinitions", "DefaultExperiment"):
        for node in root.findall(old):
            root.remove(node)
    children = list(root)
    pos = next(i for i, c in enumerate(children) if c.tag not in ("ModelExchange", "CoSimulation"))
    root.insert(pos, _unit_definitions(used))
    pos = list(root).index(variables)
    root.insert(pos, ET.Element("DefaultExperiment", startTime="0", stopTime=repr(stop_time),
                                stepSize=repr(step_size)))
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [sv.get("name") for sv in variables.findall("ScalarVariable")
               if sv.get("causality") == "output"]
    out_node = ET.SubElement(structure, "Outputs")
    for name in outputs:
        # outputs change only in doStep: no direct feedthrough from any input
        ET.SubElement(out_node, "Unknown", index=str(index[name]), dependencies="")
    init_node = ET.SubElement(structure, "InitialUnknowns")
    for name in sorted(outputs, key=index.get):
        deps = " ".join(str(index[d]) for d in sorted(initial_dependencies.get(name, ()), key=index.get))
        ET.SubElement(init_node, "Unknown", index=str(index[name]), dependencies=deps)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _rewrite_fmu(fmu, replace):
    """Rewrite the FMU zip with ``replace`` (archive name -> bytes; new names are added)."""
    tmp = fmu.with_suffix(".tmp")
    replace = dict(replace)
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = replace.pop(item.filename) if item.filename in replace else src.read(item.filename)
            dst.writestr(item, data, compress_type=zipfile.ZIP_DEFLATED)
        for name, data in replace.items():
            info = zipfile.ZipInfo(name, date_time=src.infolist()[0].date_time)
            info.external_attr = 0o755 << 16
            dst.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
    tmp.replace(fmu)


# ---------------------------------------------------------------- fmi2Error shim (Linux)
SHIM_PLATFORM = "linux64"
PYTHONFMU_SUFFIX = "_pythonfmu.so"  # pythonfmu's own library, beside the shim
FMI2_CS_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
)


class FmuBuildWarning(UserWarning):
    """An FMU was built without the fmi2Error shim."""


def shim_compiler():
    """gcc when the shim can be compiled for ``binaries/linux64`` here (Linux x86-64), else None."""
    import platform

    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return None
    return shutil.which("gcc")


def has_error_shim(fmu):
    """True when the FMU's Linux binary is the fmi2Error shim (pythonfmu's library beside it)."""
    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith(f"binaries/{SHIM_PLATFORM}/") and n.endswith(PYTHONFMU_SUFFIX)
                   for n in z.namelist())


def _libpython_defines():
    """The shim's defines for loading the Python runtime itself: this Python's libpython (its
    absolute path and its soname, for the loader's search) and its home; none for a Python
    without a shared libpython."""
    import sysconfig

    from .env import libpython

    try:
        path = libpython()
    except ConfigError:
        return []
    soname = sysconfig.get_config_var("INSTSONAME") or path.name
    return [f'-DPYTHON_LIBRARY="{path}"', f'-DPYTHON_SONAME="{soname}"',
            f'-DPYTHON_HOME="{Path(sys.base_prefix)}"']


def compile_shim(model_identifier, dest, gcc="gcc"):
    """Compile ``fmi2_error_shim.c`` for ``model_identifier`` into ``dest``; check its exports."""
    import ctypes

    cmd = [gcc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           "-fvisibility=hidden", f'-DPYTHONFMU_LIBRARY="{model_identifier}{PYTHONFMU_SUFFIX}"',
           f'-DPYTHON_VERSION="{sys.version_info.major}.{sys.version_info.minor}"',
           *_libpython_defines(),
           "-o", str(dest), str(shim_source()), "-ldl", "-lpthread"]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise FmuBuildError(f"cannot compile {shim_source().name}: {run.stderr.strip()}")
    lib = ctypes.CDLL(str(dest))  # loads no Python: pythonfmu's library is opened on first use
    missing = [f for f in FMI2_CS_FUNCTIONS if not hasattr(lib, f)]
    if missing:
        raise FmuBuildError(f"{shim_source().name} does not export {', '.join(missing)}")
    return Path(dest)


def _shim_entries(fmu, model_identifier, workdir):
    """Zip entries that put the shim in front of pythonfmu's Linux library (none without gcc)."""
    gcc = shim_compiler()
    why = ("no gcc for Linux x86-64 here" if gcc is None
           else None if shim_source().is_file() else f"{shim_source()} is missing")
    if why:
        warnings.warn(f"{fmu.name}: {why}, so binaries/{SHIM_PLATFORM} keeps pythonfmu's library alone: "
                      "a failed step returns fmi2Discard (a failed initialisation fmi2OK) with the "
                      "error logged, not fmi2Error", FmuBuildWarning, stacklevel=3)
        return {}
    folder = f"binaries/{SHIM_PLATFORM}/"
    with zipfile.ZipFile(fmu) as z:
        original = z.read(f"{folder}{model_identifier}.so")
    shim = compile_shim(model_identifier, workdir / f"{model_identifier}_shim.so", gcc)
    return {f"{folder}{model_identifier}.so": shim.read_bytes(),
            f"{folder}{model_identifier}{PYTHONFMU_SUFFIX}": original}


def validate(fmu):
    """fmpy's validation problems of an FMU (an empty list when it is valid)."""
    from fmpy.validation import validate_fmu

    return validate_fmu(str(fmu))


def build_fmu(name, out_dir=None, model_root=None):
    """Build one FMU (``MamrPlant``, ``SmcController`` or ``MocapSensor``) into ``out_dir``; return its path.

    ``out_dir`` defaults to :func:`default_fmu_dir`.  ``model_root`` bundles another copy of the
    model package (a variant) instead of the installed one.  The FMU is validated before it
    replaces ``out_dir/<name>.fmu`` in one rename, so a process reading the folder (another run
    sharing the cache) never sees a partly written file.
    """
    from pythonfmu import FmuBuilder

    out_dir = fmu_dir_or_default(out_dir, model_root)
    out_dir.mkdir(parents=True, exist_ok=True)
    model_root = Path(model_root) if model_root is not None else model_dir()
    digest = model_hash(model_root)
    with tempfile.TemporaryDirectory(prefix="mamr_fmu_") as tmp:
        workdir = Path(tmp)
        script, project_files = _stage(name, workdir, digest, model_root)
        # both slaves step with any positive step size, and save, restore and
        # serialise their whole state (fmu_src/slave_base.py)
        built = FmuBuilder.build_FMU(script, dest=workdir / "out" / f"{name}.fmu",
                                     project_files=project_files,
                                     canHandleVariableCommunicationStepSize=True,
                                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        slave_cls = _slave_class(workdir, script, name)
        with zipfile.ZipFile(built) as z:
            xml_text = z.read("modelDescription.xml")
        new_xml = complete_model_description(
            xml_text, slave_cls.units, getattr(slave_cls, "initial_dependencies", {}),
            f"{package_version()}+{digest}")
        identifier = ET.fromstring(xml_text).find("CoSimulation").get("modelIdentifier")
        entries = _shim_entries(Path(built), identifier, workdir)
        _rewrite_fmu(Path(built), {"modelDescription.xml": new_xml, **entries})
        target = out_dir / f"{name}.fmu"
        problems = validate(built)
        if problems:
            raise FmuBuildError(f"{target} does not validate: " + "; ".join(problems))
        partial = out_dir / f".{name}.fmu.{os.getpid()}.part"
        shutil.move(str(built), partial)
        os.replace(partial, target)
    return target


def _slave_class(workdir, script, name):
    import importlib.util
    import sys

    sys.path.insert(0, str(workdir))
    try:
        spec = importlib.util.spec_from_file_location(script.stem, script)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(workdir))
    return getattr(module, name)


def build_all(out_dir=None, model_root=None):
    """Build every FMU (plant, controller, sensor) into ``out_dir`` (default :func:`default_fmu_dir`);
    return their paths by name."""
    return {name: build_fmu(name, out_dir, model_root) for name in FMUS}


def ensure_fmus(out_dir=None):
    """Build the FMUs when missing or stale (:func:`fmus_stale`); return their paths.

    ``out_dir`` defaults to :func:`default_fmu_dir`, the per-user cache.
    """
    if fmus_stale(out_dir):
        return build_all(out_dir)
    return fmu_paths(out_dir)
