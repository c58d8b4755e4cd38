"""Runs of the fault monitor beside the controller, in-process (issue 14, part 2).

The loop is the Gauss-Seidel execution of the sensed system (plant -> sensor ->
controller -> plant) on the model objects directly: at each communication point the sensor
samples the true pose, the controller sets its commands from the measured pose, the
monitor takes that pose and those commands (one call, as it will inside the controller
FMU), and the plant integrates the step. The tests and benchmarks/bench_faults.py use it
to measure detection delays and false alarms; the monitor is the controller's own (it reacts to
what it concludes).
"""

import math
from dataclasses import dataclass

from .model import MocapSensor, Plant, PlantParams, SensorParams, SmcController
from .model.controller import monitor_params
from .model.params import FAULTS
from .scenarios import SCENARIOS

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
    """

    fault: int
    fault_time: float
    evidence: str
    injected: str
    onset: float
    parked: bool
    end_time: float
    exercised: float = math.nan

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


def monitored_run(run, plant=None, sensor=None, controller=None, monitor=None, step=0.01,
                  stop_time=30.0, after_detection=0.0):
    """Run one manoeuvre with the fault monitor beside the controller.

    Parameters
    ----------
    run : ScenarioRun
        Start pose and waypoints (metres, degrees).
    plant : PlantParams, optional
        The robot, with its fault (``fault``, ``fault_time``).
    sensor : SensorParams, optional
        Motion capture between the plant and the controller (None: the true pose).
    controller : ControllerParams, optional
        Controller gains (default: the defaults with the plant's geometry).
    monitor : MonitorParams, optional
        Thresholds of the controller's monitor (default: the controller's own,
        :func:`~mamr_cosim.model.controller.monitor_params`).
    step : float
        Communication step [s].
    stop_time : float
        Longest run [s].
    after_detection : float
        Keep running this long after a detection (0: stop at it) [s].

    Returns
    -------
    MonitoredRun
    """
    from .model import ControllerParams

    plant = plant if plant is not None else PlantParams()
    if controller is None:
        controller = ControllerParams(alpha=plant.alpha, b=plant.b)
    if monitor is None:
        monitor = monitor_params(controller)
    x0, y0, deg0 = run.start
    th0 = math.radians(deg0)
    robot = Plant(plant, x0, y0, th0)
    mocap = MocapSensor(sensor, x0, y0, th0) if sensor is not None else None
    ctrl = SmcController(controller, [(x, y, math.radians(d), w) for x, y, d, w in run.waypoints], monitor)
    mon = ctrl.monitor      # the controller's own: it reacts to what it concludes
    n = int(round(stop_time / step))
    t = 0.0
    exercised = math.nan
    fault = plant.fault
    driving = monitor.F_deadzone + monitor.F_margin
    for k in range(n + 1):
        t = k * step
        pose = (robot.x, robot.y, robot.theta)
        if mocap is not None:
            pose = mocap.update(t, *pose)
        F, b1, b2 = ctrl.update(t, *pose, step)
        code = mon.fault
        if fault != "none" and t >= plant.fault_time - 1e-9 and math.isnan(exercised) \
                and abs(F) >= driving and _calls_on(fault, b1, b2):
            exercised = t
        if code and t >= mon.fault_time + after_detection - 1e-9:
            break
        if ctrl.parked and abs(robot.u) < 1e-9 and abs(robot.omega) < 1e-9:
            break
        robot.step(F, b1, b2, step)
    return MonitoredRun(mon.fault, mon.fault_time, mon.evidence, plant.fault,
                        plant.fault_time if plant.fault != "none" else math.nan, ctrl.parked, t,
                        exercised)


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
