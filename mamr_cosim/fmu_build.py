"""Pack the pythonfmu wrappers and the model package into FMI 2.0 co-simulation FMUs.

Each FMU carries its own copy of ``mamr_cosim.model`` under a name that includes
a hash of the model code (``mamr_model_<hash>``), and its slave module is named
the same way, so FMUs built from different model versions can share a process.
pythonfmu's model description is then completed (units, display units, output
dependencies, initial unknowns, default experiment, version) and checked with
fmpy's ``validate_fmu``.
"""

import hashlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from importlib import metadata, resources
from pathlib import Path

from .units import CosimError

MODEL_PACKAGE = "mamr_cosim.model"
SLAVE_BASE = "mamr_cosim._fmu_src.slave_base"
DEFAULT_OUT = Path("build") / "fmus"

# FMU name -> wrapper module in fmu_src
FMUS = {"MamrPlant": "mamr_plant", "SmcController": "smc_controller"}

_BASE_UNITS = {
    "m": {"m": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
    "m/s2": {"m": 1, "s": -2}, "s": {"s": 1}, "1/s": {"s": -1}, "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "N.s/rad": {"kg": 1, "m": 1, "s": -1, "rad": -1},
}
_DEG_PER_RAD = 57.29577951308232
_DISPLAY_UNITS = {"rad": "deg", "rad/s": "deg/s"}


class FmuBuildError(CosimError):
    """An FMU could not be built or does not pass validation."""


def source_dir():
    """Folder of the pythonfmu wrappers (``fmu_src/``)."""
    return Path(str(resources.files("mamr_cosim._fmu_src")))


def model_dir():
    """Folder of the model package that the FMUs bundle."""
    return Path(__file__).resolve().parent / "model"


def source_files(model_root=None):
    """Every file an FMU is built from (for staleness checks and the hash)."""
    root = Path(model_root) if model_root is not None else model_dir()
    files = sorted(root.glob("*.py")) + sorted(source_dir().glob("*.py"))
    return files + [Path(__file__).resolve()]


def model_hash(model_root=None):
    """Short SHA-256 of the model and wrapper code: names the physics a result came from.

    ``model_root`` is another copy of the model package to hash instead of the installed one.
    """
    h = hashlib.sha256()
    for f in source_files(model_root):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def package_version():
    """Installed version of mamr-cosim."""
    try:
        return metadata.version("mamr-cosim")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def fmu_paths(out_dir=DEFAULT_OUT):
    """Paths of the FMUs in ``out_dir``, by FMU name."""
    return {name: Path(out_dir) / f"{name}.fmu" for name in FMUS}


def fmus_stale(out_dir=DEFAULT_OUT):
    """True when an FMU is missing or older than one of its sources."""
    newest = max(f.stat().st_mtime for f in source_files())
    return any(not p.exists() or p.stat().st_mtime < newest for p in fmu_paths(out_dir).values())


def _stage(name, workdir, digest, model_root):
    """Copy wrapper, slave base and model package under version-unique module names."""
    package = f"mamr_model_{digest}"
    pkg_dir = workdir / package
    pkg_dir.mkdir()
    for f in Path(model_root).glob("*.py"):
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


def complete_model_description(xml_text, units, initial_dependencies, version, stop_time=60.0,
                               step_size=0.01):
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


def _rewrite_model_description(fmu, new_xml):
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = new_xml if item.filename == "modelDescription.xml" else src.read(item.filename)
            dst.writestr(item.filename, data)
    tmp.replace(fmu)


def validate(fmu):
    """fmpy's validation problems of an FMU (an empty list when it is valid)."""
    from fmpy.validation import validate_fmu

    return validate_fmu(str(fmu))


def build_fmu(name, out_dir=DEFAULT_OUT, model_root=None):
    """Build one FMU (``MamrPlant`` or ``SmcController``) into ``out_dir``; return its path.

    ``model_root`` bundles another copy of the model package (a variant) instead of the installed one.
    """
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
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
        _rewrite_model_description(Path(built), new_xml)
        target = out_dir / f"{name}.fmu"
        shutil.move(str(built), target)
    problems = validate(target)
    if problems:
        raise FmuBuildError(f"{target} does not validate: " + "; ".join(problems))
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


def build_all(out_dir=DEFAULT_OUT, model_root=None):
    """Build both FMUs; return their paths by name."""
    return {name: build_fmu(name, out_dir, model_root) for name in FMUS}


def ensure_fmus(out_dir=DEFAULT_OUT):
    """Build the FMUs when missing or older than their sources; return their paths."""
    if fmus_stale(out_dir):
        return build_all(out_dir)
    return fmu_paths(out_dir)
