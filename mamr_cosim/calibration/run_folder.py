"""A run folder the project wrote, and the one entry point for any logged run (folder or CSV)."""

import json
from pathlib import Path

from ..errors import ConfigError
from .csv_log import load_csv, read_table, table_columns
from .frames_log import load_frames_log
from .logged_run import build_run
from .parameters import plant_parameter_names

#: pose telemetry of the HIL adapter is sampled this long before each communication point [s]
#: unless the run's plant parameters say otherwise (mamr_cosim.hil.adapter.LINK_PARAMETERS)
HIL_TELEMETRY_LEAD = 0.002


def _is_hil_slot(slot):
    from ..parking.unit_spec import is_robot

    return is_robot(str(slot))


def load_run_dir(path, lead=None, timing="auto"):
    """A run folder the project wrote (``trajectory.csv`` and ``system.json``).

    The commands are the outputs connected to ``plant.F_d``, ``plant.brake_1`` and
    ``plant.brake_2`` (system.json's connections; default ``controller.*``), the poses
    ``plant.x``, ``plant.y``, ``plant.theta``.  With Gauss-Seidel coupling and the
    commanding unit stepped before the plant (the default) row k+1 holds the command of
    [t_k, t_k+1); otherwise row k.

    Parameters
    ----------
    path : str or Path
        The run folder.
    lead : float, optional
        Pose sampled this long before each communication point [s]; default: the
        adapter's telemetry lead for a HIL run (a serial port in the plant slot), else 0.
    timing : str, optional
        ``"auto"`` (default): the robot's clock from ``frames.log`` when the folder has one
        whose poses came from the device (:func:`load_frames_log`), else the master's grid;
        ``"grid"`` or ``"device"`` to choose.

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    if timing not in ("auto", "grid", "device"):
        raise ConfigError(f"timing must be auto, grid or device (got {timing!r})")
    csv_path = path / "trajectory.csv"
    if not csv_path.is_file():
        raise ConfigError(f"run folder '{path}' has no trajectory.csv")
    system = {}
    sys_path = path / "system.json"
    if sys_path.is_file():
        try:
            system = json.loads(sys_path.read_text()).get("system", {})
        except (ValueError, AttributeError):
            raise ConfigError(f"'{sys_path}' is not a system description (JSON)") from None
    feeds = {}
    for c in system.get("connections", ["controller.F_d -> plant.F_d", "controller.brake_1 -> plant.brake_1",
                                        "controller.brake_2 -> plant.brake_2"]):
        src, _, dst = (s.strip() for s in str(c).partition("->"))
        feeds[dst] = src
    inputs = [feeds.get(f"plant.{n}", f"controller.{n}") for n in ("F_d", "brake_1", "brake_2")]
    header, rows = read_table(csv_path)
    cols = table_columns(csv_path, header, rows, ["time", *inputs, "plant.x", "plant.y", "plant.theta"])
    t, F, b1, b2, x, y, th = cols
    order = list(system.get("order", ["controller", "plant"]))
    source_unit = inputs[0].partition(".")[0]
    shifted = (system.get("coupling", "gauss-seidel") == "gauss-seidel" and source_unit in order
               and "plant" in order and order.index(source_unit) < order.index("plant"))
    raw = list(zip(F, b1, b2, strict=True))
    cmd = raw[1:] + raw[-1:] if shifted else raw
    plant_params = dict(system.get("parameters", {}).get("plant", {}))
    if lead is None:
        lead = float(plant_params.get("telemetry_lead", HIL_TELEMETRY_LEAD)) if _is_hil_slot(
            system.get("units", {}).get("plant", "model")) and system else 0.0
    physics = {k: v for k, v in plant_params.items() if k in set(plant_parameter_names())}
    frames = path / "frames.log"
    if timing != "grid" and frames.is_file():
        run = load_frames_log(frames, path.name, physics)
        if run is not None:
            return run
    if timing == "device":
        raise ConfigError(f"run folder '{path}' has no frame log with the device's poses; use timing grid")
    return build_run(path.name, str(path), t, cmd, list(zip(x, y, th, strict=True)), lead, physics)


def load_run(path, lead=None, timing="auto"):
    """A run folder or a plain CSV log (see :func:`load_run_dir`, :func:`load_csv`).

    Parameters
    ----------
    path : str or Path
        Folder with trajectory.csv, or a .csv file.
    lead : float, optional
        Pose sampled this long before each logged time [s].
    timing : str, optional
        For a run folder: ``"auto"``, ``"grid"`` or ``"device"`` (see :func:`load_run_dir`).

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    if path.is_dir():
        return load_run_dir(path, lead, timing)
    if path.is_file():
        return load_csv(path, lead or 0.0)
    raise ConfigError(f"'{path}' is neither a run folder nor a CSV file")
