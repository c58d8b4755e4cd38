"""Fault detection from the pose alone (issue 14, part 2): each fault named, in bounded time;
no false alarm on fault-free runs, ideal or with the rig's delays and a noisy, late mocap."""

import math
import random
from pathlib import Path

import pytest

from mamr_cosim.fault_check import NOISY_MOCAP as NOISY
from mamr_cosim.fault_check import PAPER_RUNS as RUNS
from mamr_cosim.fault_check import SLOW_ACTUATORS as RIG
from mamr_cosim.fault_check import envelope_case, monitored_run
from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.model.fault_monitor import FaultMonitor, MonitorParams
from mamr_cosim.model.params import FAULT_DESCRIPTION, FAULTS, Fault
from mamr_cosim.scenarios import SCENARIOS

EXP1 = SCENARIOS["exp1"].runs[0]
DRIVE_FAULTS = (Fault.DRIVE_OFF, Fault.DRIVE_STUCK)


def test_the_fault_codes_are_the_index_of_the_plants_fault_names():
    assert [f.value for f in Fault] == list(range(7))
    assert [FAULTS[f] for f in Fault] == [f.name.lower() for f in Fault]
    assert FAULT_DESCRIPTION.startswith("0=none; 1=brake_1_off; 2=brake_2_off; 3=brake_1_on")


# the scripted plant is seen noise-free, so a stalled robot repeats its pose exactly; a held
# pose counts as rest after hold_rest (1.2 s by default, above a HIL link's timeout): these
# rule tests take 0.25 s, the held-frame guard is tested with the HIL links
SCRIPTED = {"hold_rest": 0.25}


def _scripted(params, commands, h=0.01, monitor=None):
    """Drive the plant with a command script [(duration, F, b1, b2)]; the monitor watches."""
    plant = Plant(params)
    mon = FaultMonitor(monitor or MonitorParams(**SCRIPTED))
    t = 0.0
    for duration, F, b1, b2 in commands:
        for _ in range(int(round(duration / h))):
            mon.update(t, plant.x, plant.y, plant.theta, F, b1, b2)
            plant.step(F, b1, b2, h)
            t += h
    return mon


def test_a_healthy_robot_under_every_command_pattern_raises_nothing():
    cmds = [(1.0, 8.0, True, False), (0.5, 0.0, True, True), (1.0, -6.0, False, True),
            (0.5, 0.0, True, True), (1.0, 5.0, False, False), (0.6, 0.0, True, True),
            (1.0, -4.0, False, False), (1.0, 0.0, True, True),
            (0.6, 6.0, False, False), (1.0, 0.0, True, False), (0.5, 0.0, True, True)]
    for mu in (0.2, 0.7, 1.0):
        for m in (2.0, 6.0):
            mon = _scripted(PlantParams(mu_k=mu, mu_s=1.2 * mu, m=m, **RIG), cmds)
            assert mon.fault == Fault.NONE, (mu, m, mon.evidence)


@pytest.mark.parametrize("fault,cmds,code", [
    # pivot on brake 1 with brake 1 dead: the robot rolls straight
    ("brake_1_off", [(2.0, 6.0, True, False)], Fault.BRAKE_1_OFF),
    ("brake_2_off", [(2.0, -6.0, False, True)], Fault.BRAKE_2_OFF),
    # both brakes off to roll straight: the robot pivots about the stuck wheel
    ("brake_1_on", [(2.0, 5.0, False, False)], Fault.BRAKE_1_ON),
    ("brake_2_on", [(2.0, -5.0, False, False)], Fault.BRAKE_2_ON),
    # rolling, then brake 1 alone with no drive: the robot coasts on, straight
    ("brake_1_off", [(0.6, 6.0, False, False), (1.4, 0.0, True, False)], Fault.BRAKE_1_OFF),
    # rolling, then both brakes to halt: the good one holds its wheel, the other rolls on
    ("brake_2_off", [(0.6, 6.0, False, False), (1.4, 0.0, True, True)], Fault.BRAKE_2_OFF),
    # a drive command with both brakes off that does not move the robot
    ("drive_off", [(2.0, 6.0, False, False)], Fault.DRIVE_OFF),
    # rolling at 6 N, the drive sticks; the command reverses and the robot keeps accelerating
    ("drive_stuck", [(0.5, 6.0, False, False), (1.5, -6.0, False, False)], Fault.DRIVE_STUCK),
])
def test_each_fault_is_named_within_the_windows_of_its_rule(fault, cmds, code):
    onset = 0.3 if fault == "drive_stuck" else 0.0
    mon = _scripted(PlantParams(fault=fault, fault_time=onset, **RIG), cmds)
    assert mon.fault == code, mon.evidence
    # settle + two velocity windows + persistence is the least a rule needs after the pattern
    p = mon.params
    first = cmds[0][0] if len(cmds) > 1 else 0.0
    assert p.window + p.accel_span + p.settle <= mon.fault_time - first < 1.0


def test_an_ambiguous_stall_is_resolved_by_a_probe_with_both_brakes_off():
    """Brake 2 commanded with brake 1 stuck on holds the robot just as a dead drive does: the
    monitor suspects both; releasing both brakes (the probe) pivots it about wheel 1."""
    stall = [(1.0, 8.0, False, True)]
    probe = [(1.0, 5.0, False, False)]
    never = MonitorParams(resolve_time=math.inf, **SCRIPTED)
    for fault, code in (("brake_1_on", Fault.BRAKE_1_ON), ("drive_off", Fault.DRIVE_OFF)):
        mon = _scripted(PlantParams(fault=fault), stall, monitor=never)
        assert mon.fault == Fault.NONE and set(mon.suspects) == {Fault.DRIVE_OFF, Fault.BRAKE_1_ON}
        mon = _scripted(PlantParams(fault=fault), stall + probe, monitor=never)
        assert mon.fault == code, mon.evidence
        assert 1.0 + 0.48 <= mon.fault_time < 2.0


def test_an_unresolved_stall_is_drive_off_until_the_drive_is_seen_to_move_the_robot():
    mon = _scripted(PlantParams(fault="brake_1_on"), [(2.0, 8.0, False, True)])
    assert mon.fault == Fault.DRIVE_OFF and "unresolved" in mon.evidence
    mon = _scripted(PlantParams(fault="brake_1_on"), [(2.0, 8.0, False, True), (1.0, 6.0, True, False)])
    assert mon.fault == Fault.BRAKE_1_ON and "moves with brake 1 alone" in mon.evidence


# fault, onset, sensor: the code(s) it may be named and the delay after the failed actuator is
# first called on; measured beside the controller of issue 12 (about 20 % margin)
CASES = [
    ("brake_1_off", 4.0, None, (Fault.BRAKE_1_OFF,), 1.0),
    ("brake_1_off", 4.0, NOISY, (Fault.BRAKE_1_OFF,), 1.2),
    ("brake_1_off", 0.5, NOISY, (Fault.BRAKE_1_OFF,), 2.2),
    ("brake_2_off", 0.0, None, (Fault.BRAKE_2_OFF,), 0.9),
    ("brake_2_off", 0.0, NOISY, (Fault.BRAKE_2_OFF,), 1.0),
    ("brake_2_off", 4.0, None, (Fault.BRAKE_2_OFF,), 0.95),
    ("brake_2_off", 4.0, NOISY, (Fault.BRAKE_2_OFF,), 1.4),
    ("brake_2_on", 0.5, None, (Fault.BRAKE_2_ON,), 0.9),
    ("drive_off", 0.5, None, (Fault.DRIVE_OFF,), 1.4), ("drive_off", 4.0, None, (Fault.DRIVE_OFF,), 3.2),
    # a drive stuck at the start stalls the robot as a dead one does: either name, the same reaction (stop)
    ("drive_stuck", 0.5, None, DRIVE_FAULTS, 1.4),
]


@pytest.mark.parametrize("fault,onset,sensor,code,bound", CASES,
                         ids=[f"{c[0]}@{c[1]}{'-noisy' if c[2] else ''}" for c in CASES])
def test_a_fault_in_exp1_is_named_beside_the_paper_controller(fault, onset, sensor, code, bound):
    real = RIG if sensor is not None else {}
    m = monitored_run(EXP1, PlantParams(fault=fault, fault_time=onset, **real), sensor, stop_time=15.0)
    assert m.fault in code, m.evidence
    assert 0.0 < m.delay_exercised < bound


@pytest.mark.parametrize("fault", ["drive_off", "drive_stuck"])
def test_a_drive_fault_mid_slide_with_the_noisy_mocap_is_missed_not_misnamed(fault):
    # (a stuck drive mid-slide, ideal mocap, and at 0.5 s with the noisy rig are missed too beside
    # the controller of issue 12: see docs/faults.md)
    """Known limit (docs/faults.md): the robot halts with the sliding law switching the brakes
    on the mocap noise every step, so no brake is held off long enough for a stall to count
    (a healthy heavy robot stands just so); the monitor stays silent rather than guess."""
    m = monitored_run(EXP1, PlantParams(fault=fault, fault_time=4.0, **RIG), NOISY, stop_time=20.0)
    assert m.fault in (Fault.NONE,) + DRIVE_FAULTS


@pytest.mark.parametrize("step", [0.005, 0.05])
def test_the_communication_step_of_the_envelope_changes_little(step):
    """Steps of 5 and 50 ms (issue 12's range): no false alarm on exp1 with the noisy rig,
    and a dead brake named within the same 0.9 s of its first use."""
    m = monitored_run(EXP1, PlantParams(**RIG), NOISY, step=step, stop_time=40.0)
    assert m.fault == Fault.NONE, m.evidence
    m = monitored_run(EXP1, PlantParams(fault="brake_2_off"), None, step=step, stop_time=15.0)
    assert m.fault == Fault.BRAKE_2_OFF and m.delay_exercised < 0.9


@pytest.mark.parametrize("sensor", [None, NOISY], ids=["ideal", "noisy"])
def test_no_false_alarm_on_the_nine_paper_runs(sensor):
    for run in RUNS:
        for real in ({}, RIG):
            m = monitored_run(run, PlantParams(**real), sensor, stop_time=40.0)
            assert m.fault == Fault.NONE, (run.name, real, m.evidence)


def test_a_spin_braked_on_unequal_wheels_is_not_a_stuck_drive():
    """Manoeuvre 153 of examples/robustness.toml with params/rig.toml: a light robot on weak,
    unequal brakes spins at 4.7 rad/s on a backward slide; halted by both brakes, its wheels
    slide opposite ways and the stronger one's friction speeds the centre up backward
    (0.41 m/s^2): not a force of the drive (it was named drive_stuck at 11.52 s)."""
    from mamr_cosim.model import ControllerParams
    from mamr_cosim.model.sensor import SensorParams
    from mamr_cosim.params_file import load_params
    from mamr_cosim.scenarios import ScenarioRun

    rig = load_params(Path(__file__).parents[1] / "params" / "rig.toml")
    plant = PlantParams(**dict(rig["plant"], m=3.2658195819950278, mu_k_1=0.38143760888227574,
                               mu_s_1=0.4899096784498045, mu_k_2=0.21338715201882047,
                               mu_s_2=0.2264576512544842, brake_delay_on=0.02676037929465681,
                               brake_delay_off=0.008784213899657198))
    sensor = SensorParams(**dict(rig["sensor"], latency=0.013847629258436134, noise_xy=9.35343714295277e-05,
                                 noise_theta=0.0005246318829123706))
    gains = ControllerParams(lambda1=1.7188028944144396, lambda2=1.9419664238209875, Kp=17.732305412788158,
                             Kd=8.256001372839998, K1=44.52264943539763, K2=31.427474792677458)
    run = ScenarioRun("m153", (6.370672570876032, 2.968948070183009, -28.831157902978333),
                      ((0.0, 0.0, 104.28644149664109, 0),))
    m = monitored_run(run, plant, sensor, gains, step=0.045, stop_time=60.0)
    assert m.fault == Fault.NONE, (m.summary["fault"], m.fault_time)
    assert m.parked


def test_no_false_alarm_over_a_seeded_envelope_of_fault_free_manoeuvres():
    rng = random.Random(14)
    alarms = []
    for _ in range(40):
        run, plant, sensor = envelope_case(rng)
        m = monitored_run(run, plant, sensor, stop_time=20.0)
        if m.fault:
            alarms.append((run.name, plant, m.evidence))
    assert alarms == []


def test_state_saves_and_restores_through_json_mid_stall():
    """Saved while a stall is suspect, restored into a fresh monitor: the same conclusion
    at the same step as the monitor that ran on."""
    import json

    cmds = [(8.0, False, True)] * 120 + [(5.0, False, False)] * 80
    plant = Plant(PlantParams(fault="brake_1_on"))
    never = MonitorParams(resolve_time=math.inf, **SCRIPTED)
    a, b = FaultMonitor(never), None
    out_a, out_b = [], []
    for k, (F, b1, b2) in enumerate(cmds):
        t = k * 0.01
        out_a.append(a.update(t, plant.x, plant.y, plant.theta, F, b1, b2))
        if b is not None:
            out_b.append(b.update(t, plant.x, plant.y, plant.theta, F, b1, b2))
        if k == 100:
            assert a.suspects and not a.fault
            b = FaultMonitor(never)
            b.set_state(json.loads(json.dumps(a.get_state())))
        plant.step(F, b1, b2, 0.01)
    assert out_b == out_a[101:] and a.fault == b.fault == Fault.BRAKE_1_ON
    assert (a.fault_time, a.evidence) == (b.fault_time, b.evidence)


@pytest.mark.parametrize("name,value", [("window", 0.0), ("settle", -0.1), ("resolve_time", 0.0),
                                        ("resolve_time", math.nan), ("alpha", math.inf)])
def test_bad_monitor_parameters_are_refused_by_name(name, value):
    from mamr_cosim.model import ParameterError

    with pytest.raises(ParameterError, match=f"parameter {name} must"):
        MonitorParams(**{name: value})
