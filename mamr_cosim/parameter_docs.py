"""docs/parameters.md, written from the parameter declarations (``python -m mamr_cosim.parameter_docs``).

The page is generated, never edited by hand: a test fails when it differs from what
:func:`render` gives for the declarations of :mod:`mamr_cosim.model.params`.
"""

import sys
from pathlib import Path

from .model.params import CONTROLLER, MONITOR, MOVERS, OBSTACLES, PLANT, POSE, SENSOR, TARGET, WAYPOINTS

#: (title, what sets them, parameters) of each table of the page
SECTIONS = (
    ("Plant", "`[plant]` of a parameter file, `--set plant.NAME=VALUE`; FMU MamrPlant", PLANT),
    ("Plant: start pose", "the manoeuvre (scenario, `--pose`); FMU MamrPlant", POSE),
    ("Controller", "`[controller]` of a parameter file, `--set controller.NAME=VALUE`; "
     "FMU SmcController", CONTROLLER),
    ("Controller: target", "the manoeuvre (scenario, waypoints); FMU SmcController",
     (*TARGET, WAYPOINTS, OBSTACLES, MOVERS)),
    ("Motion-capture sensor", "`[sensor]` of a parameter file, `--set sensor.NAME=VALUE`; "
     "FMU MocapSensor", SENSOR),
    ("Fault monitor", "the controller's fault monitor (`MonitorParams`; its geometry and "
     "drive limit follow the controller's `alpha`, `b`, `F_max`); no FMU variable", MONITOR),
)
PAGE = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"


def _value(v):
    if isinstance(v, str):
        return f'`"{v}"`'
    return f"{v:.6g}"


def _row(p):
    unit = p.unit or "-"
    valid = ", ".join(p.choices) if p.choices else ("integer" if p.type == "Integer" else
                                                    "text" if p.type == "String" else p.bounds.text)
    return (f"| `{p.name}` | {unit} | {_value(p.default)} | {valid} | {'yes' if p.tunable else '-'} "
            f"| {p.description.replace('|', chr(92) + '|')} |")


def render():
    """The text of docs/parameters.md: one table per parameter group, in declaration order."""
    lines = ["# Parameters", "",
             "Generated from the declarations in `mamr_cosim/model/params.py` by "
             "`python -m mamr_cosim.parameter_docs`; do not edit by hand. Values are SI, angles in "
             "radians. \"tunable\": the FMU parameter may change between steps.", ""]
    for title, where, table in SECTIONS:
        lines += [f"## {title}", "", f"Set by: {where}.", "",
                  "| name | unit | default | valid values | tunable | description |",
                  "|---|---|---|---|---|---|"]
        lines += [_row(p) for p in table]
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    """Write docs/parameters.md (or the path given as the only argument).

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments after the program name.
    """
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else PAGE
    path.write_text(render(), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
