"""FMU state: save, run, restore, run again is bit-identical; branching a run from a save point."""

import json

import numpy as np
import pytest

from mamr_cosim.cosim.branch import BranchingRun
from mamr_cosim.cosim.execution import Execution
from mamr_cosim.cosim.fmi import FmiError, FmuUnit, read_variables
from mamr_cosim.errors import ConfigError
from mamr_cosim.runner import run_parameters
from mamr_cosim.scenarios import get_scenario
from mamr_cosim.system import CONNECTIONS, ORDER

EXP1 = get_scenario("exp1").runs[0]


def _master(fmus, coupling="gauss-seidel"):
    units = {slot: FmuUnit(fmus[slot], slot) for slot in ("plant", "controller")}
    return Execution(units, CONNECTIONS, ORDER, 0.01, coupling)


def _params():
    from mamr_cosim.runner import SystemDescription

    return run_parameters(EXP1, SystemDescription())


def test_model_description_declares_state_capabilities(fmus):
    from fmpy import read_model_description

    for path in fmus.values():
        cs = read_model_description(str(path)).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
        assert cs.canHandleVariableCommunicationStepSize


def test_plant_state_covers_model_state(fmus):
    """The serialised state carries the model's velocities and stick flags, not only variables."""
    u = FmuUnit(fmus["plant"], "plant")
    u.start(0.0, {"theta0": 0.3})
    u.bind(["F_d", "brake_1", "brake_2"], ["x", "u", "omega"])
    for k in range(30):
        u.set_inputs([8.0, k < 15, False])
        u.do_step(k * 0.01, 0.01)
    state = json.loads(u.get_state())
    u.stop()
    x, y, theta, speed, omega, stuck_l, stuck_r, force, *brakes, elapsed, stuck_force = state["model"]
    assert state["variables"]["u"] == speed and state["variables"]["omega"] == omega
    assert speed > 0.05 and theta != 0.3
    assert isinstance(stuck_l, bool) and stuck_r is False
    assert force == 8.0 and brakes == [False, False, False, False, None, None]
    assert elapsed == pytest.approx(0.3) and stuck_force is None       # time since the start; no fault


RIG = {"tau_motor": 0.02, "v_noload": 1.5, "brake_delay_on": 0.025, "brake_delay_off": 0.015,
       "c_roll": 0.015, "mu_k_2": 0.6, "mu_s_2": 0.8}


def _drive(unit, steps, k0=0):
    out = []
    for k in range(k0, k0 + steps):
        unit.set_inputs([12.0 if k % 7 else -4.0, k % 5 < 2, k % 3 == 0])
        unit.do_step(k * 0.01, 0.01)
        out.append(unit.get_outputs())
    return out


def test_plant_state_restores_pending_brakes_and_motor_force_bit_exactly(fmus):
    """Saved mid brake delay and mid force lag, a fresh instance continues bit for bit."""
    a = FmuUnit(fmus["plant"], "plant")
    a.start(0.0, dict(RIG))
    a.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta", "u", "omega"])
    _drive(a, 16)
    saved = a.get_state()
    model = json.loads(saved)["model"]
    assert model[12] is not None and 0.0 < model[12] < 0.025     # Brake 1 change pending
    assert 0.0 < abs(model[7]) < 12.0                             # force still lagging
    expected = _drive(a, 40, 16)
    a.stop()
    b = FmuUnit(fmus["plant"], "plant")
    b.start(0.0, {})                                  # defaults: the state brings the parameters
    b.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta", "u", "omega"])
    b.set_state(saved)
    assert _drive(b, 40, 16) == expected
    b.stop()


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_trunk_plus_branch_equals_straight_run(fmus, coupling):
    straight = _master(fmus, coupling).run(8.0, _params())
    with BranchingRun(_master(fmus, coupling), _params()) as run:
        run.advance(3.0)
        here = run.save()
        first = run.branch(here, 8.0)
        second = run.branch(here, 8.0)
    assert here.step == 300 and here.time == pytest.approx(3.0)
    rows = np.array(run.rows[:301] + first.rows[1:], dtype=float)
    assert np.array_equal(rows, np.array(straight.rows, dtype=float))
    # restore and run again: bit-identical, row by row
    assert np.array_equal(np.array(first.rows, dtype=float), np.array(second.rows, dtype=float))


def test_serialised_state_restores_into_a_fresh_instance(fmus):
    """A new FMU instance given the bytes continues exactly as the one they came from."""
    with BranchingRun(_master(fmus), _params()) as run:
        run.advance(4.0)
        here = run.save()
        reference = run.branch(here, 7.0)
    # fresh instances started with default parameters: the state brings pose, speeds,
    # controller phase, rate estimates and the frozen S1 line with it
    with BranchingRun(_master(fmus), {}) as other:
        again = other.branch(here, 7.0)
    assert np.array_equal(np.array(reference.rows, dtype=float), np.array(again.rows, dtype=float))
    phase = reference.column("controller.phase")
    assert phase[0] > 0  # the save point is mid-manoeuvre, not the initial state


def test_branch_with_other_parameters_and_inputs(fmus):
    with BranchingRun(_master(fmus), _params()) as run:
        run.advance(2.0)
        here = run.save()
        base = run.branch(here, 30.0, stop_when="controller.parked")
        slippery = run.branch(here, 30.0, parameters={"plant": {"mu_k": 0.35, "mu_s": 0.45}},
                              stop_when="controller.parked")
        coast = run.branch(here, 3.0, inputs={"plant.F_d": 0.0, "plant.brake_1": True, "plant.brake_2": True})
        back = run.branch(here, 30.0, stop_when="controller.parked")
    assert base.stopped_by == "condition"
    assert np.array_equal(np.array(base.rows, dtype=float), np.array(back.rows, dtype=float))
    # same start point, other floor: a measurably different path
    n = min(len(base.rows), len(slippery.rows))
    dx = base.column("plant.x")[:n] - slippery.column("plant.x")[:n]
    dy = base.column("plant.y")[:n] - slippery.column("plant.y")[:n]
    assert np.max(np.hypot(dx, dy)) > 0.01
    # both brakes on and no drive: the robot comes to rest and stays put
    speed = coast.column("plant.u")
    assert abs(speed[-1]) < 1e-12 and abs(coast.column("plant.omega")[-1]) < 1e-12
    assert len(coast.rows) == 101


def test_branch_refuses_fixed_parameters_and_bad_values(fmus):
    with BranchingRun(_master(fmus), _params()) as run:
        run.advance(0.5)
        here = run.save()
        with pytest.raises(ConfigError, match="no tunable parameter named 'm'"):
            run.branch(here, 1.0, parameters={"plant": {"m": 5.0}})
        with pytest.raises(ConfigError, match="not a connected input"):
            run.branch(here, 1.0, inputs={"plant.mu_k": 1.0})
        with pytest.raises(FmiError, match="mu_s"):
            run.branch(here, 1.0, parameters={"plant": {"mu_k": 0.9, "mu_s": 0.5}})


def test_tunable_parameters_are_declared(fmus):
    plant = read_variables(fmus["plant"])
    assert {n for n, v in plant.items() if v.causality == "parameter"} >= {"mu_k", "mu_s", "m", "x0"}
    from fmpy import read_model_description

    md = {v.name: v for v in read_model_description(str(fmus["plant"])).modelVariables}
    assert md["mu_k"].variability == "tunable" and md["m"].variability == "fixed"
    assert md["x0"].variability == "fixed"
    assert all(md[n].variability == "tunable" for n in ("mu_k_1", "mu_s_1", "mu_k_2", "mu_s_2", "c_roll"))
    assert all(md[n].variability == "fixed" for n in ("tau_motor", "v_noload", "brake_delay_on"))
    assert float(md["mu_k_1"].start) == -1.0 and float(md["v_noload"].start) == 0.0
    ctrl = {v.name: v for v in read_model_description(str(fmus["controller"])).modelVariables}
    assert ctrl["Kp"].variability == "tunable" and ctrl["waypoints"].variability == "fixed"


def test_a_branch_leaves_the_trunk_where_it_was(fmus):
    straight = _master(fmus).run(3.0, _params())
    with BranchingRun(_master(fmus), _params()) as run:
        run.advance(1.0)
        here = run.save()
        icy = run.branch(here, 2.5, parameters={"plant": {"mu_k": 0.3, "mu_s": 0.4}})
        assert icy.rows[-1][0] == pytest.approx(2.5)
        run.advance(3.0)
        times = [r[0] for r in run.rows]
        assert times == pytest.approx([k * 0.01 for k in range(301)])
        assert run.rows == straight.rows            # the branch's floor did not leak into the trunk


def test_a_failed_start_stops_the_units_already_started(fmus):
    master = _master(fmus)
    with pytest.raises(FmiError, match="parameter m must be positive"):
        with BranchingRun(master, {"plant": {"m": -1.0}}):
            pass
    assert all(u._fmu is None and u._dir is None for u in master.units.values())
