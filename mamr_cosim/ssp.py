"""The closed loop as an SSP 1.0 package (``.ssp``): SystemStructure.ssd, both FMUs, parameter sets.

Layout of the archive::

    SystemStructure.ssd          components, connectors, connections, default experiment,
                                 and the master settings (step, coupling, order, stop
                                 condition) as an annotation of type ``org.mamr-cosim.master``
    resources/MamrPlant.fmu
    resources/SmcController.fmu
    resources/plant.ssv          parameter set of each component (SSV 1.0)
    resources/controller.ssv

:func:`write_ssp` writes one for a scenario run; :func:`read_ssp` reads it back into
a :class:`~mamr_cosim.runner.SystemDescription` and a scenario run.
"""

import math
import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .cosim.fmi import read_variables
from .defaults import COUPLING, STEP, STOP_TIME
from .errors import ConfigError
from .model import parse_waypoints
from .model.params import POSE, TARGET, WAYPOINTS
from .parking.manoeuvre import Manoeuvre
from .parking.run import run_parameters
from .parking.system import SystemDescription

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "mamr": "urn:mamr-cosim:ssp-master",
}
MASTER_ANNOTATION = "org.mamr-cosim.master"
FMU_TYPE = "application/x-fmu-sharedlibrary"
_NEEDED = ("plant", "controller")

for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def _typed(parent, prefix, typ, value=None, unit=""):
    attrs = {}
    if value is not None:
        attrs["value"] = _format(typ, value)
    if unit and typ == "Real":
        attrs["unit"] = unit
    return ET.SubElement(parent, _q(prefix, typ), attrs)


def _format(typ, value):
    if typ == "Real":
        return repr(float(value))
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _parameter_set(name, parameters, variables):
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    for key in sorted(parameters):
        v = variables.get(key)
        if v is None or v.causality != "parameter":
            raise ConfigError(f"{name}: '{key}' is not a parameter of the FMU")
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=key)
        _typed(p, "ssv", v.type, parameters[key], v.unit)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(path, run, system=None):
    """Write the closed loop of ``run`` (a Manoeuvre) with ``system``'s FMUs and settings as ``path``."""
    system = system or SystemDescription()
    path = Path(path)
    fmus = {name: Path(str(spec)) for name, spec in system.units.items()}
    for slot, fmu in fmus.items():
        if fmu.suffix != ".fmu" or not fmu.is_file():
            raise ConfigError(f"{slot}: an SSP needs an FMU file (got '{fmu}')")
    variables = {slot: read_variables(fmu) for slot, fmu in fmus.items()}
    parameters = run_parameters(run, system)
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=run.name)
    sysnode = ET.SubElement(root, _q("ssd", "System"), name="mamr_parking",
                            description="MAMR plant and SMC parking controller in closed loop")
    elements = ET.SubElement(sysnode, _q("ssd", "Elements"))
    for slot, fmu in fmus.items():
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=slot, type=FMU_TYPE,
                             source=f"resources/{fmu.name}")
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        for v in variables[slot].values():
            if v.causality in ("input", "output", "parameter"):
                c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
                _typed(c, "ssc", v.type, unit=v.unit)
        bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
        ET.SubElement(bindings, _q("ssd", "ParameterBinding"), source=f"resources/{slot}.ssv")
    connections = ET.SubElement(sysnode, _q("ssd", "Connections"))
    for text in system.connections:
        src, dst = (p.strip() for p in text.split("->"))
        (se, sc), (ee, ec) = src.split(".", 1), dst.split(".", 1)
        ET.SubElement(connections, _q("ssd", "Connection"), startElement=se, startConnector=sc,
                      endElement=ee, endConnector=ec)
    ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0", stopTime=repr(float(system.stop_time)))
    annotations = ET.SubElement(root, _q("ssd", "Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), type=MASTER_ANNOTATION)
    ET.SubElement(annotation, _q("mamr", "Master"), stepSize=repr(float(system.step)),
                  coupling=system.coupling, order=" ".join(system.order), stopWhen=system.stop_when or "")
    ET.indent(root)
    ssd = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    # every parameter set is made (each name checked against its FMU) before anything is
    # written, and the package is written to a temporary file that replaces ``path`` only
    # when whole: an error leaves no package, nor a broken one, at ``path``
    ssvs = {slot: _parameter_set(slot, parameters[slot], variables[slot]) for slot in fmus}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            for slot, fmu in fmus.items():
                z.write(fmu, f"resources/{fmu.name}")
                z.writestr(f"resources/{slot}.ssv", ssvs[slot])
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _parse_value(node):
    typ = node.tag.split("}")[1]
    text = node.get("value")
    if typ == "Real":
        return float(text)
    if typ == "Integer":
        return int(text)
    if typ == "Boolean":
        return text in ("true", "1")
    return text


def read_ssp(path, extract_dir):
    """Read an ``.ssp`` written by :func:`write_ssp`; unpack its FMUs into ``extract_dir``.

    With ``extract_dir`` None nothing is unpacked (the units name the FMUs inside the package).

    Returns
    -------
    (SystemDescription, Manoeuvre)
    """
    try:
        return _read_ssp(Path(path), extract_dir)
    except (KeyError, AttributeError, TypeError, ValueError, IndexError, ET.ParseError) as exc:
        if isinstance(exc, ConfigError):
            raise
        what = f"missing member {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        raise ConfigError(f"{path} is not an SSP package this tool can run ({what})") from None


def _read_ssp(path, extract_dir):
    if not path.is_file():
        raise ConfigError(f"SSP file not found: {path}")
    try:
        z = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise ConfigError(f"{path} is not an SSP archive (not a zip file)") from None
    with z:
        try:
            root = ET.fromstring(z.read("SystemStructure.ssd"))
        except KeyError:
            raise ConfigError(f"{path} has no SystemStructure.ssd") from None
        system = root.find("ssd:System", NS)
        slots, params = {}, {}
        for comp in system.findall("ssd:Elements/ssd:Component", NS):
            name, source = comp.get("name"), comp.get("source")
            if extract_dir is None:
                slots[name] = Path(source)          # only read: where it would be unpacked
            else:
                target = Path(extract_dir) / name / Path(source).name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(z.read(source))
                slots[name] = target
            params[name] = {}
            for b in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                ssv = ET.fromstring(z.read(b.get("source")))
                for p in ssv.findall("ssv:Parameters/ssv:Parameter", NS):
                    params[name][p.get("name")] = _parse_value(list(p)[0])
        missing = set(_NEEDED) - set(slots)
        if missing:
            raise ConfigError(f"{path}: no component named {', '.join(sorted(missing))}")
        connections = tuple(f"{c.get('startElement')}.{c.get('startConnector')} -> "
                            f"{c.get('endElement')}.{c.get('endConnector')}"
                            for c in system.findall("ssd:Connections/ssd:Connection", NS))
        settings = {}
        for a in root.findall("ssd:Annotations/ssc:Annotation", NS):
            if a.get("type") == MASTER_ANNOTATION:
                settings = a.find("mamr:Master", NS).attrib
        experiment = root.find("ssd:DefaultExperiment", NS)
    stop_time = float(experiment.get("stopTime", STOP_TIME)) if experiment is not None else STOP_TIME
    plant, controller = params["plant"], params["controller"]
    x0, y0, theta0 = (plant.get(p.name, p.default) for p in POSE)
    start = (x0, y0, math.degrees(theta0))
    text = controller.get(WAYPOINTS.name, WAYPOINTS.default)
    points = parse_waypoints(text) if text.strip() else [
        tuple(controller.get(p.name, p.default) for p in TARGET) + (0,)]
    run = Manoeuvre(root.get("name") or path.stem, start,
                    tuple((x, y, math.degrees(t), d) for x, y, t, d in points))
    description = SystemDescription(
        units=slots, parameters=params, connections=connections,
        order=tuple(settings.get("order", "controller plant").split()),
        step=float(settings.get("stepSize", STEP)), coupling=settings.get("coupling", COUPLING),
        stop_time=stop_time, stop_when=settings.get("stopWhen") or None)
    return description, run
