"""The master: time base, recording as it runs, connections, coupling schemes."""

import csv

import pytest

from mamr_cosim.cosim.coupling import GaussSeidel, Jacobi
from mamr_cosim.cosim.execution import CsvRecorder, Execution, Observer
from mamr_cosim.cosim.manipulators import InputOverride, Manipulator
from mamr_cosim.errors import ConfigError, CosimError
from mamr_cosim.parking.model_units import ModelControllerUnit, ModelPlantUnit
from mamr_cosim.runner import run_parameters, run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import CONNECTIONS, ORDER, SystemDescription

RUN = SCENARIOS["exp1"].runs[0]


def _master(plant=None, coupling="gauss-seidel", step=0.01):
    units = {"controller": ModelControllerUnit(), "plant": plant or ModelPlantUnit()}
    return Execution(units, CONNECTIONS, ORDER, step, coupling)


def test_time_is_t0_plus_k_h_exactly():
    m = _master(step=0.01)
    res = m.run(0.5 + 3.0, run_parameters(RUN, SystemDescription()), start_time=0.5)
    times = [r[0] for r in res.rows]
    assert times == [0.5 + k * 0.01 for k in range(len(times))]
    assert len(times) == 301


class FailingPlant(ModelPlantUnit):
    """The in-process plant, with a unit failure injected at t = 1 s."""

    def do_step(self, t, h):
        if t >= 1.0 - 1e-9:
            raise CosimError("plant: link lost")
        super().do_step(t, h)


def test_csv_keeps_every_computed_row_when_a_unit_fails(tmp_path):
    m = _master(plant=FailingPlant())
    path = tmp_path / "trajectory.csv"
    with pytest.raises(CosimError, match="link lost"):
        m.run(10.0, run_parameters(RUN, SystemDescription()), observers=[CsvRecorder(path, flush_rows=1000)])
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and "plant.x" in rows[0] and "controller.phase" in rows[0]
    assert len(rows) == 1 + 101                       # t = 0.00 ... 1.00
    assert float(rows[-1][0]) == pytest.approx(1.0)


def test_unknown_variable_in_a_connection_is_named():
    units = {"controller": ModelControllerUnit(), "plant": ModelPlantUnit()}
    with pytest.raises(ConfigError, match="unit 'plant' has no output named 'xx'"):
        Execution(units, ["plant.xx -> controller.x"], ORDER)
    with pytest.raises(ConfigError, match="no unit named 'robot'"):
        Execution(units, ["robot.x -> controller.x"], ORDER)
    with pytest.raises(ConfigError, match="must look like"):
        Execution(units, ["plant.x controller.x"], ORDER)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_both_couplings_park(coupling):
    system = SystemDescription(plant="model", controller="model", coupling=coupling)
    summary, _ = run_scenario(RUN, system)
    assert summary["parked"] and summary["position_error"] <= 0.02


def test_jacobi_delays_the_command_by_one_step():
    gs = _master().run(2.0, run_parameters(RUN, SystemDescription()))
    ja = _master(coupling="jacobi").run(2.0, run_parameters(RUN, SystemDescription()))
    i_f = gs.columns.index("controller.F_d")
    i_x = gs.columns.index("plant.x")
    # controller outputs match; the plant sees them one step later under Jacobi
    assert gs.rows[1][i_f] == ja.rows[1][i_f]
    assert gs.rows[1][i_x] != ja.rows[1][i_x]
    assert ja.rows[1][i_x] == 0.0                    # first Jacobi plant step uses F_d = 0


def test_a_coupling_is_an_algorithm_object_named_by_its_string():
    params = run_parameters(RUN, SystemDescription())
    by_name = _master(coupling="jacobi").run(2.0, params)
    m = _master(coupling=Jacobi())
    assert m.coupling == "jacobi" and m.run(2.0, params).rows == by_name.rows

    class Reversed(GaussSeidel):
        """Gauss-Seidel in the opposite order: the plant moves first, on the command of t_{k-1}."""

        name = "reversed"

        def step(self, plan, values, t, h):
            super().step(plan[::-1], values, t, h)

    rev = _master(coupling=Reversed()).run(2.0, params)
    # the plant stepped first on the previous command: Jacobi's plant, Gauss-Seidel's controller order
    i_x = rev.columns.index("plant.x")
    assert [r[i_x] for r in rev.rows[:3]] == [r[i_x] for r in by_name.rows[:3]]
    with pytest.raises(ConfigError, match="coupling must be one of gauss-seidel, jacobi"):
        _master(coupling="leapfrog")


def test_stop_condition_ends_the_run_at_the_first_true_row():
    res = _master().run(60.0, run_parameters(RUN, SystemDescription()), stop_when="controller.parked")
    i = res.columns.index("controller.parked")
    assert res.stopped_by == "condition"
    assert res.rows[-1][i] == 1 and not any(r[i] for r in res.rows[:-1])


class _Says(Observer):
    """An observer that would like the run to end at a given step: observers only observe."""

    def __init__(self, k):
        self.k = k

    def stepped(self, execution):
        return "observer" if execution.step_index == self.k else None


class _Ends(Manipulator):
    def __init__(self, k, reason):
        self.k, self.reason = k, reason

    def stepped(self, execution):
        return self.reason if execution.step_index >= self.k else None


def test_only_a_manipulator_ends_a_run_and_the_last_reason_wins():
    params = run_parameters(RUN, SystemDescription())
    res = _master().run(1.0, params, observers=[_Says(10)])
    assert res.stopped_by == "time limit" and len(res.rows) == 101
    res = _master().run(1.0, params, manipulators=[_Ends(30, "first"), _Ends(20, "second")])
    assert res.stopped_by == "second" and res.rows[-1][0] == pytest.approx(0.2)
    res = _master().run(1.0, params, manipulators=[_Ends(20, "second"), _Ends(20, "third")])
    assert res.stopped_by == "third" and len(res.rows) == 21


def test_an_input_override_holds_for_its_run_only():
    params = run_parameters(RUN, SystemDescription())
    m = _master()
    held = m.run(1.0, params, manipulators=[InputOverride({"plant.F_d": 0.0})], keep_started=True)
    i = held.columns.index("plant.x")
    assert {r[i] for r in held.rows} == {0.0}             # no force: the robot stays where it starts
    free = m.run(1.0, params)
    assert free.rows[-1][i] != 0.0


def test_a_failed_run_leaves_a_summary_saying_why(tmp_path):
    import json

    system = SystemDescription(plant=FailingPlant(), controller="model")
    with pytest.raises(CosimError, match="link lost"):
        run_scenario(RUN, system, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["error"] == "error: plant: link lost"
    assert summary["sim_time"] == pytest.approx(1.0) and summary["parked"] is False


def test_stepping_order_must_name_every_unit_once():
    units = {"controller": ModelControllerUnit(), "plant": ModelPlantUnit()}
    with pytest.raises(ConfigError, match="must name every unit"):
        Execution(units, CONNECTIONS, ["plant"])
    with pytest.raises(ConfigError, match="must name every unit"):
        Execution(units, CONNECTIONS, ["plant", "plant", "controller"])


def test_a_unit_object_that_cannot_be_copied_runs_with_a_run_folder(tmp_path):
    """system.json names a unit object by its kind; the object is never copied."""
    import json
    import threading

    class LockedPlant(ModelPlantUnit):
        def __init__(self):
            super().__init__()
            self.lock = threading.Lock()

    system = SystemDescription(plant=LockedPlant(), controller="model", stop_time=1.0)
    summary, _ = run_scenario(RUN, system, tmp_path)
    assert json.loads((tmp_path / "system.json").read_text())["system"]["units"]["plant"] == "LockedPlant"
    assert summary["sim_time"] == pytest.approx(1.0)
