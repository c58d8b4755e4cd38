"""Fault runs and their case tables (issue 14): the envelope draw, the paper runs, the rig settings.

A fault run is an ordinary run with ``plant.fault`` set: :func:`monitored_run` runs a
manoeuvre through :func:`~mamr_cosim.parking.run.execute` on the in-process model units
(with the motion-capture sensor between the plant and the controller when one is given)
and reads what the controller's fault monitor concluded from the ``controller.fault`` and
``controller.fault_time`` outputs.  The tests and benchmarks/bench_faults.py use it to
measure detection delays, false alarms and the degraded strategies.
"""

import math
from dataclasses import asdict, dataclass

from .cosim.manipulators import Manipulator
from .defaults import STEP
from .model import PlantParams, SensorParams
from .model.controller import monitor_params
from .model.params import FAULTS
from .parking.run import execute
from .parking.scenarios import SCENARIOS
from .parking.system import SystemDescription, with_sensor

#: the nine runs of the paper's experiments
PAPER_RUNS = tuple(r for s in SCENARIOS.values() for r in s.runs)
#: a 120 Hz mocap at the envelope's worst: 20 ms late, 1 mm and 0.3 deg noise
NOISY_MOCAP = SensorParams(latency=0.02, noise_xy=0.001, noise_theta=math.radians(0.3), seed=3)
#: the envelope's slowest actuators: 30 ms brake delays, 20 ms motor lag, speed limit, rolling loss
SLOW_ACTUATORS = dict(brake_delay_on=0.03, brake_delay_off=0.03, tau_motor=0.02, v_noload=1.5,
                      c_roll=0.015)


def envelope_case(rng, fault="none", fault_time=0.0):
    """One manoeuvre of issue 12's envelope, drawn with ``rng`` (a ``random.Random``).

    mu_k in [0.2, 1.0], mu_s in [mu_k, 1.3 mu_k], mass 2-6 kg (inertia scaled with it),
    brake delays up to 30 ms, motor lag up to 20 ms, rolling resistance up to 0.02; mocap
    latency up to 20 ms, noise up to 1 mm and 0.3 deg; one of the paper's runs.

    Returns
    -------
    tuple
        ``(run, PlantParams, SensorParams)``.
    """
    mu_k = rng.uniform(0.2, 1.0)
    m = rng.uniform(2.0, 6.0)
    plant = PlantParams(m=m, I=0.05 * m / 3.0, mu_k=mu_k, mu_s=mu_k * rng.uniform(1.0, 1.3),
                        brake_delay_on=rng.uniform(0, 0.03), brake_delay_off=rng.uniform(0, 0.03),
                        tau_motor=rng.uniform(0, 0.02), c_roll=rng.uniform(0, 0.02),
                        fault=fault, fault_time=fault_time)
    sensor = SensorParams(latency=rng.uniform(0, 0.02), noise_xy=rng.uniform(0, 0.001),
                          noise_theta=rng.uniform(0, math.radians(0.3)), seed=rng.randrange(1 << 30))
    return rng.choice(PAPER_RUNS), plant, sensor


@dataclass
class MonitoredRun:
    """What one run gave: the monitor's conclusion and how the manoeuvre ended.

    Attributes
    ----------
    fault : int
        Fault code the monitor concluded (0: none).
    fault_time : float
        When it concluded it [s] (nan: never).
    evidence : str
        The monitor's reason.
    injected : str
        Fault the plant had (a name of ``FAULTS``).
    onset : float
        When the injected fault began [s].
    parked : bool
        The controller parked (fault-free runs: the manoeuvre succeeded).
    end_time : float
        Time the run ended [s].
    exercised : float
        First time from the onset the commands call on the failed actuator (the fault can
        show only then): brake i on with the other off (``brake_i_off``), brake i off
        (``brake_i_on``), any drive command with a brake off (drive faults); with
        ``|F_d| >=`` the monitor's driving threshold [s] (nan: never).
    summary : dict
        The run's summary (:meth:`~mamr_cosim.parking.outcome.Outcome.as_summary`).
    """

    fault: int
    fault_time: float
    evidence: str
    injected: str
    onset: float
    parked: bool
    end_time: float
    exercised: float = math.nan
    summary: dict = None

    @property
    def delay(self):
        """Detection delay after the onset [s] (nan when nothing was concluded)."""
        return self.fault_time - self.onset

    @property
    def delay_exercised(self):
        """Detection delay after the failed actuator was first called on [s]."""
        return self.fault_time - self.exercised

    @property
    def named(self):
        """The name of the concluded fault."""
        return FAULTS[self.fault]


class _StopAfterDetection(Manipulator):
    """Ends a run ``after`` seconds after the controller concluded a fault."""

    def __init__(self, after):
        self.after = after

    def started(self, execution):
        cols = execution.columns
        self._i = cols.index("controller.fault") - 1
        self._j = cols.index("controller.fault_time") - 1

    def stepped(self, execution):
        v = execution.values
        if v[self._i] and execution.time >= v[self._j] + self.after - 1e-9:
            return "fault concluded"
        return None


def monitored_run(run, plant=None, sensor=None, controller=None, step=STEP, stop_time=30.0,
                  after_detection=None):
    """Run one manoeuvre (the project's one run path) and see what the controller's monitor concluded.

    The system is the in-process model units (bit-identical to the FMUs), with the
    motion-capture sensor between the plant and the controller when ``sensor`` is given;
    the run goes through :func:`~mamr_cosim.parking.run.execute` like any other.

    Parameters
    ----------
    run : Manoeuvre
        Start pose and waypoints (metres, degrees).
    plant : PlantParams, optional
        The robot, with its fault (``fault``, ``fault_time``).
    sensor : SensorParams, optional
        Motion capture between the plant and the controller (None: the true pose).
    controller : ControllerParams, optional
        Controller gains (default: the defaults with the plant's geometry).
    step : float
        Communication step [s].
    stop_time : float
        Longest run [s].
    after_detection : float, optional
        End the run this long after a detection (None: run on until it parks, stops or
        reaches ``stop_time``) [s].

    Returns
    -------
    MonitoredRun
    """
    from .model import ControllerParams

    plant = plant if plant is not None else PlantParams()
    if controller is None:
        controller = ControllerParams(alpha=plant.alpha, b=plant.b)
    system = SystemDescription(plant="model", controller="model", plant_parameters=asdict(plant),
                               controller_parameters=asdict(controller), step=step, stop_time=stop_time)
    if sensor is not None:
        system = with_sensor(system, "model", asdict(sensor))
    stops = () if after_detection is None else (_StopAfterDetection(after_detection),)
    outcome, result = execute(run, system, manipulators=stops)
    summary = outcome.as_summary()
    cols = result.columns
    code = outcome.fault_code
    t_fault = outcome.fault_time if code else math.nan
    exercised = math.nan
    if plant.fault != "none":
        iF, i1, i2 = (cols.index(f"controller.{n}") for n in ("F_d", "brake_1", "brake_2"))
        mp = monitor_params(controller)
        driving = mp.F_deadzone + mp.F_margin
        for r in result.rows:
            t = r[0] - step             # row k: the command applied over [t_{k-1}, t_k]
            if t >= plant.fault_time - 1e-9 and abs(r[iF]) >= driving \
                    and _calls_on(plant.fault, bool(r[i1]), bool(r[i2])):
                exercised = t
                break
    return MonitoredRun(code, t_fault, "", plant.fault,
                        plant.fault_time if plant.fault != "none" else math.nan, summary["parked"],
                        summary["sim_time"], exercised, summary)


def _calls_on(fault, brake_1, brake_2):
    """Whether commands with these brakes (and a drive force) call on the failed actuator."""
    if fault == "brake_1_off":
        return brake_1 and not brake_2
    if fault == "brake_2_off":
        return brake_2 and not brake_1
    if fault == "brake_1_on":
        return not brake_1
    if fault == "brake_2_on":
        return not brake_2
    return not (brake_1 and brake_2)
