"""Regression check: every named scenario through the FMUs against stored reference trajectories.

A reference folder holds one small CSV per run (``time``, ``plant.x``, ``plant.y``,
``plant.theta`` at every ``EVERY``-th communication point, and the last one) and a
``manifest.json`` with the step, coupling, parameters and model hash the references
were made with, and each run's final pose and time to park.

The deviations are taken (by :func:`compare`) at the reference's sample times,
that is at every ``EVERY``-th communication point of the reference run and its
last one, and, when the new run goes on after the reference's last sample, at
each of the new run's communication points after it.  At the reference times the
new run is interpolated linearly (exact when it has the same step); a trajectory
that has already ended is held at its last pose.  New-run points that fall
between two reference samples are not compared.  A run passes when, at those
times,

* the position deviates by at most :data:`POSITION_TOL` [m],
* the heading deviates by at most :data:`HEADING_TOL_DEG` [deg],

and it parks exactly when the reference parks, within :data:`PARK_TIME_TOL` [s].

Without a ``system``, the runs use the FMUs with the step and coupling recorded
in the manifest, but *not* its parameters: they run with the FMUs' defaults plus
the ``parameters`` given to :func:`verify_scenarios` (``--set``).  When those
differ from the manifest's, the report carries a note (not a failure), and the
runs fail wherever those parameters change the trajectories.
"""

import json
import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .api import Simulation, default_system, read_trajectory, with_changes, write_csv
from .errors import ConfigError, CosimError
from .parking.run import execute
from .parking.scenarios import SCENARIOS
from .parking.system import with_sensor
from .shipped import is_packaged
from .shipped import reference_dir as shipped_references

MANIFEST = "manifest.json"
FORMAT = 1
COLUMNS = ("time", "plant.x", "plant.y", "plant.theta")
EVERY = 5                  # keep every 5th communication point (0.05 s at the default step)
POSITION_TOL = 2e-3        # m
HEADING_TOL_DEG = 0.5      # deg
PARK_TIME_TOL = 0.1        # s
DIGITS = 10                # significant digits stored in the reference CSVs


@dataclass
class VerifyCase:
    """The comparison of one run with its reference.

    Parameters
    ----------
    scenario : str
        Name of the scenario the run belongs to (``exp1`` ... ``exp5``).
    run : str
        Name of the run (the reference CSV is ``<run>.csv``).
    max_position_dev : float or None
        Largest distance between the run's and the reference's position [m]
        (None when there was nothing to compare).
    max_heading_dev : float or None
        Largest heading difference [deg].
    final_position_error : float or None
        Distance of the run's final position from its target [m].
    final_heading_error : float or None
        Final heading minus target heading [deg].
    time_to_park, ref_time_to_park : float or None
        When the run and the reference parked [s] (None: did not park).
    failures : list of str
        Why the run failed; empty when it passed.
    wall_time : float
        Seconds the run took.
    """

    scenario: str
    run: str
    max_position_dev: float = None
    max_heading_dev: float = None
    final_position_error: float = None
    final_heading_error: float = None
    time_to_park: float = None
    ref_time_to_park: float = None
    failures: list = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def passed(self):
        """True when the run is within every tolerance."""
        return not self.failures


@dataclass
class VerifyReport:
    """What :func:`verify_scenarios` found.

    Parameters
    ----------
    reference_dir : Path
        The reference folder.
    cases : list of VerifyCase
        One per run, in scenario order.
    manifest : dict
        The manifest the runs were compared with (the new one after an update).
    notes : list of str
        Remarks that are not failures (model changed, stale reference files).
    updated : bool
        True when the references were rewritten.
    changes : list of str
        After an update: what changed in each reference, one line each.
    """

    reference_dir: Path
    cases: list
    manifest: dict
    notes: list = field(default_factory=list)
    updated: bool = False
    changes: list = field(default_factory=list)

    @property
    def passed(self):
        """True when every run passed (always True after an update)."""
        return self.updated or all(c.passed for c in self.cases)

    @property
    def failed(self):
        """The failing cases."""
        return [] if self.updated else [c for c in self.cases if not c.passed]


def read_manifest(reference_dir):
    """The manifest of a reference folder, or None when there is none.

    Parameters
    ----------
    reference_dir : str or Path
        The reference folder.
    """
    path = Path(reference_dir) / MANIFEST
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except ValueError as exc:
        raise ConfigError(f"{path} is not valid JSON ({exc}); "
                          "rewrite it with 'mamr-cosim verify --update'") from None
    if manifest.get("format") != FORMAT:
        raise ConfigError(f"{path} has format {manifest.get('format')!r}, this version reads {FORMAT}; "
                          "rewrite it with 'mamr-cosim verify --update'")
    return manifest


def compare(reference, trajectory):
    """Largest position and heading deviation between two trajectories.

    Both are sampled at the reference's times and at the times of ``trajectory``
    after the reference ends; each is held at its last pose after it ends (a
    parked robot stays put).  The reference is decimated, so it is never
    interpolated between its samples: ``trajectory`` is (exactly, when both
    share the communication step).  Headings are unwrapped before
    interpolation and their difference wrapped to (-180, 180] deg.

    Parameters
    ----------
    reference, trajectory : dict
        Arrays by column name with at least ``time``, ``plant.x``, ``plant.y``
        and ``plant.theta`` (radians).

    Returns
    -------
    tuple of float
        (max position deviation [m], max heading deviation [deg]).
    """
    import numpy as np

    t_r, t_n = np.asarray(reference["time"], float), np.asarray(trajectory["time"], float)
    grid = np.concatenate([t_r, t_n[t_n > t_r[-1]]])

    def sample(data, t, name):
        values = np.asarray(data[name], float)
        if name == "plant.theta":
            values = np.unwrap(values)
        return np.interp(grid, t, values)

    dx = sample(trajectory, t_n, "plant.x") - sample(reference, t_r, "plant.x")
    dy = sample(trajectory, t_n, "plant.y") - sample(reference, t_r, "plant.y")
    dth = sample(trajectory, t_n, "plant.theta") - sample(reference, t_r, "plant.theta")
    dth = (dth + math.pi) % (2 * math.pi) - math.pi
    return float(np.max(np.hypot(dx, dy))), float(np.degrees(np.max(np.abs(dth))))


def _runs():
    return [(s.name, r) for s in SCENARIOS.values() for r in s.runs]


def _system(manifest, system, fmu_dir, parameters):
    """The system the runs use: ``system``, or the FMUs with the manifest's step and coupling.

    Only ``step`` and ``coupling`` are taken from the manifest (and only when
    ``system`` is None); its ``parameters`` are never applied.  The runs set the
    parameters of ``system`` (none for the default system) plus ``parameters``;
    :func:`verify_scenarios` notes a difference from the manifest's parameters.

    Parameters
    ----------
    manifest : dict or None
        The reference folder's manifest (None when there is none yet).
    system : SystemDescription or None
        The system under test, used as it is apart from ``parameters``.
    fmu_dir : str or Path or None
        Where the FMUs are built (when ``system`` is None; None: the per-user cache).
    parameters : dict or None
        ``{"plant": {...}, "controller": {...}}`` added to the system's parameters.

    Returns
    -------
    SystemDescription

    Raises
    ------
    ConfigError
        When ``parameters`` names a unit other than plant or controller.
    """
    if system is None:
        fields = {}
        if manifest is not None:
            fields = {"step": manifest["step"], "coupling": manifest["coupling"]}
        system = default_system(fmu_dir, **fields)
    parameters = parameters or {}
    if "sensor" in parameters and "sensor" not in system.units:
        from .fmu.build import fmu_paths

        system = with_sensor(system, fmu_paths(fmu_dir)["MocapSensor"])
    unknown = set(parameters) - set(system.units)
    if unknown:
        raise ConfigError(f"parameters given for unknown unit {', '.join(sorted(unknown))} "
                          f"(units: {', '.join(system.units)})")
    return with_changes(system, parameters=parameters)


def _fmt_time(t):
    return "-" if t is None else f"{t:.2f}"


def _check(case, sim, ref_entry, ref_data, missing_fails=True):
    s = sim.summary
    case.final_position_error = s["position_error"]
    case.final_heading_error = s["heading_error_deg"]
    case.time_to_park = s["time_to_park"]
    if ref_entry is None or ref_data is None:
        if missing_fails:
            case.failures.append("no reference (run 'mamr-cosim verify --update' to create it)")
        return
    case.ref_time_to_park = ref_entry.get("time_to_park")
    case.max_position_dev, case.max_heading_dev = compare(ref_data, sim.as_arrays())
    if case.max_position_dev > POSITION_TOL:
        case.failures.append(f"position deviates by {1000 * case.max_position_dev:.1f} mm "
                             f"(tolerance {1000 * POSITION_TOL:.1f} mm)")
    if case.max_heading_dev > HEADING_TOL_DEG:
        case.failures.append(f"heading deviates by {case.max_heading_dev:.2f} deg "
                             f"(tolerance {HEADING_TOL_DEG:.2f} deg)")
    ref_t, t = case.ref_time_to_park, case.time_to_park
    if (ref_t is None) != (t is None):
        did = "did" if ref_t is not None else "did not"
        case.failures.append(f"parked: {t is not None} but the reference {did} "
                             f"(reference time to park {_fmt_time(ref_t)} s)")
    elif t is not None and abs(t - ref_t) > PARK_TIME_TOL:
        case.failures.append(f"parks after {t:.2f} s, reference {ref_t:.2f} s "
                             f"(tolerance {PARK_TIME_TOL:.2f} s)")


def _entry(scenario, sim):
    s = sim.summary
    return {"scenario": scenario, "csv": f"{sim.run.name}.csv", "rows": len(sim.result.rows),
            "parked": s["parked"], "time_to_park": s["time_to_park"],
            "final_pose": [round(v, 9) for v in s["final_pose"]],
            "position_error": round(s["position_error"], 9),
            "heading_error_deg": round(s["heading_error_deg"], 9)}


def _write_reference(path, sim):
    rows = [[float(f"{v:.{DIGITS}g}") for v in row] for row in _pick(sim)]
    write_csv(path, COLUMNS, rows)


def _pick(sim):
    idx = [sim.result.columns.index(c) for c in COLUMNS]
    rows = sim.result.rows
    keep = list(range(0, len(rows), EVERY))
    if keep[-1] != len(rows) - 1:
        keep.append(len(rows) - 1)
    return [[rows[k][i] for i in idx] for k in keep]


def _describe_change(case, old_entry, old_data, new_entry):
    name = case.run
    if old_entry is None or old_data is None:
        return f"{name}: new reference ({new_entry['rows']} rows, "\
               f"time to park {_fmt_time(new_entry['time_to_park'])} s)"
    what = "unchanged within tolerance" if case.passed else "CHANGED"
    if (case.max_position_dev < 1e-9 and case.max_heading_dev < 1e-6
            and case.time_to_park == case.ref_time_to_park):
        what = "unchanged"
    return (f"{name}: {what}: max deviation from the old reference {1000 * case.max_position_dev:.2f} mm, "
            f"{case.max_heading_dev:.3f} deg; time to park {_fmt_time(case.ref_time_to_park)} -> "
            f"{_fmt_time(case.time_to_park)} s; final error {1000 * old_entry['position_error']:.1f} -> "
            f"{1000 * new_entry['position_error']:.1f} mm")


def _manifest_changes(old, new):
    if old is None:
        return [f"manifest: new (model {new['model_hash']}, step {new['step']:g} s, {new['coupling']})"]
    out = []
    for key in ("model_hash", "step", "coupling", "parameters"):
        if old.get(key) != new.get(key):
            out.append(f"manifest: {key} {json.dumps(old.get(key))} -> {json.dumps(new.get(key))}")
    return out


def verify_scenarios(reference_dir=None, system=None, update=False, fmu_dir=None,
                     parameters=None):
    """Run every named scenario and compare each run with its stored reference.

    Parameters
    ----------
    reference_dir : str or Path, optional
        Folder of the reference CSVs and ``manifest.json`` (default: the paper runs' references the
        package ships, :func:`mamr_cosim.shipped.reference_dir`: a checkout's ``tests/reference``, or
        the installed wheel's copy, which ``update`` refuses to rewrite).
    system : SystemDescription, optional
        The system under test (default: the FMUs in ``fmu_dir`` with the step and
        coupling recorded in the manifest; the manifest's parameters are not
        applied, see ``parameters``).
    update : bool, optional
        Rewrite the references from these runs instead of checking them, and
        describe what changed in :attr:`VerifyReport.changes`.
    fmu_dir : str or Path, optional
        Where the FMUs are built (when ``system`` is not given; default the per-user cache).
    parameters : dict, optional
        ``{"plant": {...}, "controller": {...}}`` FMU parameters to set on top of
        the system's, e.g. ``{"controller": {"Kp": 30.0}}``.  These (with the
        system's) are the only parameters the runs use: references written with
        parameters are checked against the same parameters only when they are
        given again.  A difference from the manifest's parameters is reported in
        :attr:`VerifyReport.notes`.

    Returns
    -------
    VerifyReport
    """
    ref = shipped_references() if reference_dir is None else Path(reference_dir)
    if update and is_packaged(ref):
        raise ConfigError(f"the references in {ref} are the installed package's: --update does not "
                          "rewrite them; give --reference DIR for a folder of your own")
    manifest = read_manifest(ref)
    if manifest is None and not update:
        raise ConfigError(f"no references in {ref} (no {MANIFEST}); "
                          "create them with 'mamr-cosim verify --update'")
    system = _system(manifest, system, fmu_dir, parameters)
    old_runs = (manifest or {}).get("runs", {})
    cases, sims = _run_cases(system, ref, old_runs, update)
    model_hash = next((s.summary.get("model_hash") for _, s, _, _ in sims if s.summary.get("model_hash")), "")
    stale = sorted(set(old_runs) - {run.name for _, run in _runs()})
    if not update:
        return VerifyReport(ref, cases, manifest, _notes(manifest, system, model_hash, stale))
    return _rewrite(ref, manifest, system, model_hash, cases, sims, stale)


def _run_cases(system, ref, old_runs, update):
    """Every scenario's runs on ``system``, each checked against its reference.

    Returns ``(cases, sims)``: a :class:`VerifyCase` per run, and ``(scenario, Simulation,
    reference entry, reference data)`` per run that ran.  A run that fails is a failed case
    (with ``update``: an error, the references stay as they are).
    """
    cases, sims = [], []
    for scenario, run in _runs():
        case = VerifyCase(scenario, run.name)
        wall = time.perf_counter()
        try:
            outcome, result = execute(run, system)       # the one run function, no run folder
            sim = Simulation(run, system, outcome.as_summary(), result)
        except ConfigError:
            raise                       # a user error: a one-line message, not a failed run
        except (CosimError, ValueError) as exc:
            text = " ".join(str(exc).split())
            case.failures.append(f"run failed: {text}")
            if update:
                raise CosimError(f"{run.name}: {text}; references not updated") from None
            cases.append(case)
            continue
        case.wall_time = time.perf_counter() - wall
        entry = old_runs.get(run.name)
        data = _load(ref, entry)
        _check(case, sim, entry, data, missing_fails=not update)
        cases.append(case)
        sims.append((scenario, sim, entry, data))
    return cases, sims


def _notes(manifest, system, model_hash, stale):
    """What a check notes beside its cases: another model, other parameters, stale references."""
    notes = []
    if manifest.get("model_hash") and model_hash and manifest["model_hash"] != model_hash:
        notes.append(f"model code changed since the references were written "
                     f"({manifest['model_hash']} -> {model_hash})")
    if manifest.get("parameters") != _parameters(system):
        notes.append(f"parameters differ from the references': {json.dumps(_parameters(system))} "
                     f"vs {json.dumps(manifest.get('parameters'))}")
    if stale:
        notes.append(f"references without a scenario: {', '.join(stale)} (--update removes them)")
    return notes


def _rewrite(ref, manifest, system, model_hash, cases, sims, stale):
    """Write the references and the manifest from these runs; the report says what changed."""
    old_runs = (manifest or {}).get("runs", {})
    new = {"format": FORMAT, "model_hash": model_hash, "step": system.step, "coupling": system.coupling,
           "every": EVERY, "columns": list(COLUMNS), "parameters": _parameters(system),
           "tolerances": {"position_m": POSITION_TOL, "heading_deg": HEADING_TOL_DEG,
                          "time_to_park_s": PARK_TIME_TOL},
           "runs": {}}
    changes = _manifest_changes(manifest, new)
    ref.mkdir(parents=True, exist_ok=True)
    for case, (scenario, sim, old_entry, old_data) in zip(cases, sims, strict=True):
        entry = _entry(scenario, sim)
        new["runs"][sim.run.name] = entry
        changes.append(_describe_change(case, old_entry, old_data, entry))
        _write_reference(ref / entry["csv"], sim)
    for name in stale:
        (ref / old_runs[name].get("csv", f"{name}.csv")).unlink(missing_ok=True)
        changes.append(f"{name}: removed (no such scenario any more)")
    (ref / MANIFEST).write_text(json.dumps(new, indent=2) + "\n")
    return VerifyReport(ref, cases, new, [], updated=True, changes=changes)


def _parameters(system):
    return {n: dict(system.parameters.get(n, {})) for n in ("plant", "controller")} | {
        n: dict(p) for n, p in system.parameters.items() if n not in ("plant", "controller")}


def _load(ref, entry):
    if entry is None:
        return None
    path = ref / entry.get("csv", "")
    if not path.is_file():
        return None
    return read_trajectory(path)


def _num(v, scale=1.0, fmt="{:.1f}"):
    return "-" if v is None else fmt.format(scale * v)


def format_table(report):
    """The report as a plain-text table, one run a line, then the failures.

    Parameters
    ----------
    report : VerifyReport
        What :func:`verify_scenarios` returned.

    Returns
    -------
    str
    """
    m = report.manifest
    lines = [f"verify: {len(report.cases)} runs against {report.reference_dir} "
             f"(model {m.get('model_hash') or '?'}, step {m.get('step', 0):g} s, {m.get('coupling', '?')})",
             f"tolerances: position {1000 * POSITION_TOL:.1f} mm, heading {HEADING_TOL_DEG:.2f} deg, "
             f"time to park {PARK_TIME_TOL:.2f} s"]
    head = ("scenario", "run", "max dpos [mm]", "max dhead [deg]", "final err [mm]", "final err [deg]",
            "park [s]", "ref park [s]", "result")
    rows = []
    for c in report.cases:
        rows.append((c.scenario, c.run, _num(c.max_position_dev, 1000, "{:.2f}"),
                     _num(c.max_heading_dev, 1, "{:.3f}"), _num(c.final_position_error, 1000),
                     _num(c.final_heading_error, 1, "{:+.2f}"), _fmt_time(c.time_to_park),
                     _fmt_time(c.ref_time_to_park),
                     ("updated" if report.updated else "pass" if c.passed else "FAIL")))
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    left = 2

    def line(r):
        cells = zip(r, widths, strict=True)
        return "  ".join(v.ljust(w) if i < left else v.rjust(w) for i, (v, w) in enumerate(cells))

    lines.append(line(head))
    lines.append("  ".join("-" * w for w in widths))
    lines.extend(line(r) for r in rows)
    lines.extend(f"FAIL {c.run}: {'; '.join(c.failures)}" for c in report.failed)
    lines.extend(f"note: {n}" for n in report.notes)
    if report.updated:
        lines.append(f"references rewritten in {report.reference_dir}:")
        lines.extend(f"  {c}" for c in report.changes)
    else:
        n_fail = len(report.failed)
        lines.append(f"{len(report.cases) - n_fail} passed, {n_fail} failed")
    return "\n".join(lines)


def write_junit(report, path):
    """Write the report as JUnit XML (one test case per run) for CI systems.

    Parameters
    ----------
    report : VerifyReport
        What :func:`verify_scenarios` returned.
    path : str or Path
        The XML file to write (its folder is created).

    Returns
    -------
    Path
    """
    failures = len(report.failed)
    total = sum(c.wall_time for c in report.cases)
    suites = ET.Element("testsuites", name="mamr-cosim verify", tests=str(len(report.cases)),
                        failures=str(failures), errors="0", time=f"{total:.3f}")
    suite = ET.SubElement(suites, "testsuite", name="mamr-cosim verify", tests=str(len(report.cases)),
                          failures=str(failures), errors="0", skipped="0", time=f"{total:.3f}")
    props = ET.SubElement(suite, "properties")
    m = report.manifest
    for key, value in (("reference_dir", str(report.reference_dir)), ("model_hash", m.get("model_hash", "")),
                       ("step", str(m.get("step", ""))), ("coupling", m.get("coupling", "")),
                       ("position_tol_m", repr(POSITION_TOL)), ("heading_tol_deg", repr(HEADING_TOL_DEG)),
                       ("time_to_park_tol_s", repr(PARK_TIME_TOL))):
        ET.SubElement(props, "property", name=key, value=value)
    for c in report.cases:
        tc = ET.SubElement(suite, "testcase", classname=f"verify.{c.scenario}", name=c.run,
                           time=f"{c.wall_time:.3f}")
        detail = (f"max position deviation {_num(c.max_position_dev, 1000, '{:.2f}')} mm, "
                  f"max heading deviation {_num(c.max_heading_dev, 1, '{:.3f}')} deg, "
                  f"final error {_num(c.final_position_error, 1000)} mm "
                  f"{_num(c.final_heading_error, 1, '{:+.2f}')} deg, "
                  f"time to park {_fmt_time(c.time_to_park)} s (reference {_fmt_time(c.ref_time_to_park)} s)")
        if c.failures and not report.updated:
            fail = ET.SubElement(tc, "failure", message="; ".join(c.failures), type="regression")
            fail.text = detail
        else:
            ET.SubElement(tc, "system-out").text = detail
    ET.indent(suites)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(suites).write(path, encoding="utf-8", xml_declaration=True)
    return path


def cmd_verify(args, parameters):
    """The ``mamr-cosim verify`` command: print the table, write JUnit XML, return the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        ``reference``, ``update``, ``junit`` and ``fmu_dir``.
    parameters : dict
        Parsed ``--set`` overrides, ``{"plant": {...}, "controller": {...}}``.

    Returns
    -------
    int
        0 when every run passed (or the references were updated), 1 otherwise.
    """
    report = verify_scenarios(args.reference, update=args.update, fmu_dir=args.fmu_dir,
                              parameters=parameters)
    print(format_table(report), flush=True)
    if args.junit:
        write_junit(report, args.junit)
    return 0 if report.passed else 1
