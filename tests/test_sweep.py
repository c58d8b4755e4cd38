"""Sweeps: the sweep file, reset against a fresh run, rows, and sweeps on a real two-worker LocalCluster."""

import csv
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mamr_cosim import sweep as sw
from mamr_cosim.cosim.execution import Execution
from mamr_cosim.cosim.fmi import FmuUnit
from mamr_cosim.errors import ConfigError
from mamr_cosim.runner import run_parameters, run_scenario
from mamr_cosim.scenarios import SCENARIOS, ScenarioRun
from mamr_cosim.sweep_plots import plot_sweep
from mamr_cosim.system import CONNECTIONS, ORDER, STOP_WHEN, SystemDescription

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "sweep_small.toml"
FULL = ROOT / "examples" / "capture_volume.toml"

GRID_AND_RANDOM = """
[sweep]
seed = 7
samples = 3
stop_time = 20.0
[start]
x = {min = -1.0, max = 1.0, n = 5}
y = [0.0, 1.0]
[plant]
mu_k = {uniform = [0.5, 0.8]}
m = 3.5
[controller]
Kp = {choice = [10.0, 20.0]}
lambda1 = {normal = [2.0, 0.1]}
"""


# ------------------------------------------------------------------ the sweep file
def test_grid_and_random_axes_give_reproducible_manoeuvres():
    s = sw.parse_sweep(GRID_AND_RANDOM)
    assert len(s) == 5 * 2 * 3
    ms = s.manoeuvres()
    assert [m["id"] for m in ms] == list(range(30))
    assert sorted({m["start_x"] for m in ms}) == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert {m["start_y"] for m in ms} == {0.0, 1.0}
    assert {m["start_deg"] for m in ms} == {30.0}          # default start heading
    assert {(m["target_x"], m["target_y"], m["target_deg"]) for m in ms} == {(2.0, 0.0, 0.0)}
    assert {m["plant.m"] for m in ms} == {3.5}
    assert {m["controller.Kp"] for m in ms} == {10.0, 20.0}
    mu = [m["plant.mu_k"] for m in ms]
    assert all(0.5 <= v <= 0.8 for v in mu) and len(set(mu)) == 30
    lam = [m["controller.lambda1"] for m in ms]
    assert abs(sum(lam) / 30 - 2.0) < 0.1
    assert [m["sample"] for m in ms[:6]] == [0, 1, 2, 0, 1, 2]
    assert sw.parse_sweep(GRID_AND_RANDOM).manoeuvres() == ms
    other = sw.parse_sweep(GRID_AND_RANDOM.replace("seed = 7", "seed = 8")).manoeuvres()
    assert [m["plant.mu_k"] for m in other] != mu
    assert s.columns[:10] == ["id", "sample", "start_x", "start_y", "start_deg", "target_x", "target_y",
                              "target_deg", "plant.mu_k", "plant.m"]
    for name in ("parked", "position_error", "heading_error_deg", "time_to_park", "brake_switches", "error"):
        assert name in s.columns


ENVELOPE = """
[sweep]
seed = 3
samples = 40
stop_time = 30.0
step = {choice = [0.005, 0.02, 0.05]}
[plant]
mu_k_1 = {uniform = [0.2, 1.0]}
mu_s_1 = {uniform = [1.0, 1.3], times = "mu_k_1"}
[sensor]
latency = {uniform = [0.0, 0.02]}
noise_theta = {uniform = [0.0, 0.005]}
"""


def test_relative_quantities_a_step_and_the_sensor_per_manoeuvre():
    s = sw.parse_sweep(ENVELOPE)
    assert s.sensed and s.step_columns == ["step"]
    assert s.columns[8:13] == ["step", "plant.mu_k_1", "plant.mu_s_1", "sensor.latency", "sensor.noise_theta"]
    ms = s.manoeuvres()
    assert {m["step"] for m in ms} == {0.005, 0.02, 0.05}
    ratio = [m["plant.mu_s_1"] / m["plant.mu_k_1"] for m in ms]
    assert all(1.0 <= r <= 1.3 for r in ratio) and max(ratio) - min(ratio) > 0.2
    assert all(0.0 <= m["sensor.latency"] <= 0.02 for m in ms)
    assert s.settings()["axes"]["plant.mu_s_1"]["times"] == "plant.mu_k_1"
    # each manoeuvre runs at its own step, with the sensor between plant and controller
    s.units = "model"
    job = sw._job(s, {})
    assert "sensor" in job["units"]
    for m in ms[:4]:
        row = sw.run_manoeuvre(m, job)
        assert not row["error"], row["error"]
        n = row["sim_time"] / m["step"]
        assert abs(n - round(n)) < 1e-6


def test_examples_are_within_their_budgets():
    small = sw.load_sweep(SMALL)
    assert 40 <= len(small) <= 50
    full = sw.load_sweep(FULL)
    assert len(full) >= 1000
    assert len({m["start_deg"] for m in full.manoeuvres()}) >= 4


@pytest.mark.parametrize("text, words", [
    ("[plant]\nfriction = 0.5\n", ["[plant]", "friction", "mu_k"]),
    ("[start]\nx = {uniform = [0, 1]}\n", ["seed"]),
    ("[start]\nx = {lo = 0, hi = 1}\n", ["start_x", "uniform"]),
    ("[start]\nx = {uniform = [1, 0]}\n[sweep]\nseed = 1\n", ["low <= high"]),
    ("[sweep]\nsamples = 0\n", ["samples"]),
    ("[sweep]\nworkers = 3\n", ["sweep.workers"]),
    ("[robot]\nm = 3\n", ["robot"]),
    ("[start]\nx = []\n", ["empty"]),
    ("[start]\nx = 'one'\n", ["finite number"]),
    ("[start\nx = 1\n", ["TOML"]),
    # relative axes and the step axis
    ("[sweep]\nseed = 1\n[plant]\nmu_s = {uniform = [1, 2], times = 'friction'}\n", ["times", "[plant]"]),
    ("[sweep]\nseed = 1\n[plant]\nmu_s = {uniform = [1, 2], times = 'mu_k'}\n", ["absolute axis"]),
    ("[plant]\nmu_k = 0.5\nmu_s = {times = 'mu_k'}\n", ["sweep file: plant.mu_s"]),
    ("[sweep]\nstep = [0.01, 0.0]\n", ["sweep.step must be positive"]),
])
def test_sweep_file_errors_name_the_problem(text, words):
    with pytest.raises(ConfigError) as err:
        sw.parse_sweep(text)
    for w in words:
        assert w in str(err.value)


# ------------------------------------------------------------------ reset against fresh
def _master(fmus):
    return Execution({k: FmuUnit(fmus[k], k) for k in ("plant", "controller")}, CONNECTIONS, ORDER, 0.01)


def test_reset_unit_reproduces_a_fresh_run_exactly(fmus):
    system = SystemDescription()
    exp1 = SCENARIOS["exp1"].runs[0]
    other = ScenarioRun("other", (0.3, -0.5, -40.0), ((2.0, 0.5, 20.0, 0),))
    p_other = run_parameters(other, system)
    p_other["plant"].update(mu_k=0.5, m=4.0)
    p_other["controller"].update(lambda1=3.0, Kp=20.0)
    fresh = _master(fmus).run(60.0, run_parameters(exp1, system), stop_when=STOP_WHEN)

    m = _master(fmus)
    first = m.run(60.0, p_other, stop_when=STOP_WHEN, keep_started=True)
    plant = m.units["plant"]
    fmu_object = plant._fmu
    again = m.run(60.0, run_parameters(exp1, system), stop_when=STOP_WHEN, keep_started=True)
    assert plant._fmu is fmu_object                 # the same instance, reset, not a new one
    assert first.rows != fresh.rows
    # every recorded value of every step is bit-identical: parameters of the first run
    # (mu_k, m, lambda1, Kp) did not survive the reset
    assert len(again.rows) == len(fresh.rows) > 900
    assert again.rows == fresh.rows
    m.stop()
    assert plant._fmu is None and m.units["controller"]._fmu is None


def test_a_failed_run_stops_the_kept_units(fmus):
    m = _master(fmus)
    exp1 = SCENARIOS["exp1"].runs[0]
    params = run_parameters(exp1, SystemDescription())
    m.run(5.0, params, stop_when=STOP_WHEN, keep_started=True)
    assert m.units["plant"]._fmu is not None
    bad = {"plant": dict(params["plant"], mu_k=0.95), "controller": params["controller"]}
    with pytest.raises(Exception, match="mu_s must be >= mu_k"):
        m.run(5.0, bad, stop_when=STOP_WHEN, keep_started=True)
    assert m.units["plant"]._fmu is None and m.units["controller"]._fmu is None
    r = m.run(60.0, params, stop_when=STOP_WHEN, keep_started=True)   # starts afresh
    assert r.stopped_by == "condition"
    m.stop()


# ------------------------------------------------------------------ one manoeuvre, in this process
def _job(fmus, **kw):
    job = {"units": {"controller": str(fmus["controller"]), "plant": str(fmus["plant"])}, "step": 0.01,
           "coupling": "gauss-seidel", "stop_time": 60.0, "wall_limit": 60.0}
    job.update(kw)
    return job


def _manoeuvre(i, start, **params):
    m = {"id": i, "sample": 0, "start_x": start[0], "start_y": start[1], "start_deg": start[2],
         "target_x": 2.0, "target_y": 0.0, "target_deg": 0.0}
    m.update(params)
    return m


def test_run_manoeuvre_rows_match_the_runner_and_carry_errors(fmus, monkeypatch):
    monkeypatch.setattr(sw, "_LOCAL", threading.local())
    job = _job(fmus)
    row = sw.run_manoeuvre(_manoeuvre(0, (0.0, 1.0, 30.0)), job)
    summary, _ = run_scenario(SCENARIOS["exp1"].runs[0],
                              SystemDescription(plant=fmus["plant"], controller=fmus["controller"]))
    assert row["error"] == "" and row["setup"] == "start"
    assert row["parked"] is True
    for key in ("position_error", "heading_error_deg", "time_to_park", "brake_switches", "sim_time"):
        assert row[key] == summary[key]
    assert row["position_error"] < 0.02 and 5.0 < row["time_to_park"] < 30.0
    assert row["fault"] == "none" and row["fault_time"] == ""

    # the controller's conclusion about an injected fault is in the row (issue 14)
    dead = sw.run_manoeuvre(_manoeuvre(6, (0.0, 1.0, 30.0), **{"plant.fault": "drive_off",
                                                               "plant.fault_time": 5.0}), job)
    assert dead["fault"] == "drive_off" and 5.0 < dead["fault_time"] < 6.0
    assert dead["stopped_by"] == "drive fault" and dead["parked"] is False

    bad = sw.run_manoeuvre(_manoeuvre(1, (0.0, 1.0, 30.0), **{"plant.mu_k": 0.95, "plant.mu_s": 0.9}), job)
    assert "mu_s must be >= mu_k" in bad["error"]
    assert bad["parked"] == "" and bad["position_error"] == "" and "\n" not in bad["error"]

    slow = sw.run_manoeuvre(_manoeuvre(2, (0.0, 1.0, 30.0)), _job(fmus, wall_limit=0.01))
    assert "wall-clock limit of 0.01 s exceeded" in slow["error"]

    again = sw.run_manoeuvre(_manoeuvre(3, (0.0, 1.0, 30.0)), job)
    assert again["setup"] == "start"                       # after an error the units start afresh
    assert again["position_error"] == row["position_error"]
    then = sw.run_manoeuvre(_manoeuvre(4, (0.0, 1.0, 30.0)), job)
    assert then["setup"] == "reset" and float(then["setup_time"]) < 0.05
    assert then["position_error"] == row["position_error"]

    limit = sw.run_manoeuvre(_manoeuvre(5, (0.0, 1.0, 30.0)), _job(fmus, stop_time=2.0))
    assert limit["error"] == "" and limit["parked"] is False and limit["stopped_by"] == "time limit"
    assert limit["time_to_park"] == "" and limit["sim_time"] == pytest.approx(2.0)


def test_results_file_repairs_a_cut_last_line(tmp_path):
    cols = ["id", "a", "error"]
    path = tmp_path / "results.csv"
    path.write_text("id,a,error\n0,1.5,\n1,2.5,boom\n2,3")
    f = sw.ResultsFile(path, cols)
    done = f.finished()
    assert sorted(done) == [0, 1] and done[1]["error"] == "boom"
    assert path.read_text() == "id,a,error\n0,1.5,\n1,2.5,boom\n"
    with pytest.raises(ConfigError, match="other columns"):
        sw.ResultsFile(path, ["id", "b", "error"]).finished()


# ------------------------------------------------------------------ on a real LocalCluster
@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_small_sweep_on_two_workers(client, fmu_dir, tmp_path, fmus, monkeypatch):
    s = sw.load_sweep(SMALL)
    report = sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False)
    assert report.complete
    plot_sweep(tmp_path)
    assert (report.total, report.ran, report.already_done, report.errors) == (48, 48, 0, 0)
    rows = sw.read_results(tmp_path / "results.csv")
    assert sorted(r["id"] for r in rows) == list(range(48))
    assert all(r["error"] == "" for r in rows)
    assert all(r["parked"] is True for r in rows)
    assert max(r["position_error"] for r in rows) < 0.1
    assert all(abs(r["heading_error_deg"]) < 2.0 for r in rows)
    assert all(0 < r["time_to_park"] <= 30.0 for r in rows)
    # both workers ran manoeuvres; each loaded its FMUs once and reset them for every other one
    workers = {r["worker"] for r in rows}
    assert len(workers) == 2
    for w in workers:
        setups = [r["setup"] for r in rows if r["worker"] == w]
        assert setups.count("start") == 1 and setups.count("reset") == len(setups) - 1
    resets = [r["setup_time"] for r in rows if r["setup"] == "reset"]
    runs = [r["run_time"] for r in rows]
    assert sum(resets) / len(resets) < 0.1 * sum(runs) / len(runs)
    # a row from the cluster is the same manoeuvre run here
    monkeypatch.setattr(sw, "_LOCAL", threading.local())
    m = s.manoeuvres()[17]
    here = sw.run_manoeuvre(m, sw_job(s, fmus))
    there = next(r for r in rows if r["id"] == 17)
    for key in ("position_error", "heading_error_deg", "time_to_park", "final_x", "plant.mu_k"):
        assert there[key] == here[key]
    for name in ("capture_volume.png", "errors.png", "time_to_park.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 10_000


def sw_job(s, fmus):
    return _job(fmus, step=s.step, coupling=s.coupling, stop_time=s.stop_time, wall_limit=s.wall_limit)


def test_failing_manoeuvres_are_rows_not_a_failed_sweep(client, fmu_dir, tmp_path):
    text = """
[sweep]
seed = 3
samples = 1
stop_time = 20.0
[start]
x = [0.0, 0.5]
[plant]
mu_s = 0.9
mu_k = [0.6, 0.95]
"""
    report = sw.run_sweep(sw.parse_sweep(text), tmp_path, fmu_dir=fmu_dir, client=client, progress=False)
    assert (report.ran, report.errors) == (4, 2)
    rows = sw.read_results(tmp_path / "results.csv")
    for r in rows:
        if r["plant.mu_k"] == 0.95:
            assert "mu_s must be >= mu_k" in r["error"] and r["parked"] is None
        else:
            assert r["error"] == "" and r["parked"] is True


def test_resume_after_an_interruption(client, fmu_dir, tmp_path):
    s = sw.load_sweep(SMALL)

    def interrupt_after(n):
        seen = []

        def on_row(row):
            seen.append(row["id"])
            if len(seen) == n:
                raise KeyboardInterrupt
        return on_row

    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False, on_row=interrupt_after(12))
    path = tmp_path / "results.csv"
    before = path.read_text()
    assert len(_rows(path)) == 12
    with open(path, "a") as f:                          # a crash in the middle of writing a row
        f.write("47,1,0.5,1.0,60.0,2.0")
    with pytest.raises(ConfigError, match="--resume"):
        sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False)
    changed = sw.parse_sweep(SMALL.read_text().replace("seed = 2024", "seed = 2025"), str(SMALL))
    with pytest.raises(ConfigError, match="different sweep file"):
        sw.run_sweep(changed, tmp_path, fmu_dir=fmu_dir, client=client, progress=False, resume=True)

    ran = []
    report = sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False, resume=True,
                          on_row=lambda r: ran.append(r["id"]))
    assert (report.already_done, report.ran, report.errors) == (12, 36, 0)
    after = path.read_text()
    assert after.startswith(before)                     # the finished rows are untouched
    ids = [int(r["id"]) for r in _rows(path)]
    assert sorted(ids) == list(range(48))               # complete and unique
    assert set(ran).isdisjoint(int(r["id"]) for r in _rows(path)[:12])
    report = sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False, resume=True)
    assert (report.already_done, report.ran) == (48, 0)


# the two end-to-end failures of a real cluster (a killed worker, a lost scheduler) start their own
# LocalCluster and run the 48 manoeuvres again: marked slow, CI runs them; the default run keeps
# test_only_what_a_task_gave_is_a_row, what the sweep makes of a lost, retried or cancelled task
@pytest.mark.slow
def test_a_worker_killed_mid_sweep(fmu_dir, tmp_path):
    from dask.distributed import Client, LocalCluster

    s = sw.load_sweep(SMALL)
    killed = {}

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        def on_row(row):
            if killed or len((tmp_path / "results.csv").read_text().splitlines()) < 8:
                return
            processing = c.processing()
            addr = next(a for a, keys in processing.items() if keys)
            pid = c.run(os.getpid, workers=[addr])[addr]
            killed.update(pid=pid, ids={int(k.rsplit("-", 1)[1]) for k in processing[addr]},
                          at=time.perf_counter())
            os.kill(pid, signal.SIGKILL)

        report = sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=c, progress=False, on_row=on_row)
    assert killed["ids"]
    assert (report.ran, report.errors) == (48, 0)
    rows = sw.read_results(tmp_path / "results.csv")
    assert sorted(r["id"] for r in rows) == list(range(48))     # complete and unique
    assert all(r["parked"] is True and r["error"] == "" for r in rows)
    dead = f":{killed['pid']}"
    assert any(r["worker"].endswith(dead) for r in rows)        # it had run manoeuvres before
    for r in rows:
        if r["id"] in killed["ids"]:                            # what it was running was run again elsewhere
            assert not r["worker"].endswith(dead)
    # the retried manoeuvres give the same numbers as anywhere else: compare with a clean sweep
    reference = {m["id"]: m for m in s.manoeuvres()}
    assert all(math.isclose(r["plant.mu_k"], reference[r["id"]]["plant.mu_k"]) for r in rows)


THREADED = """
[sweep]
seed = 5
samples = 1
stop_time = 30.0
[start]
x = [-1.0, 0.0, 0.5]
y = [-1.0, 1.0]
deg = [0.0, 60.0]
[plant]
mu_k = {uniform = [0.5, 0.8]}
mu_s = 0.9
"""


@pytest.mark.slow  # a second cluster; test_small_sweep_on_two_workers stays in the default run
def test_a_worker_with_two_threads_gives_the_one_thread_results(client, fmu_dir, tmp_path):
    from dask.distributed import Client, LocalCluster

    s = sw.parse_sweep(THREADED)
    assert len(s) == 12
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        report = sw.run_sweep(s, tmp_path / "threads", fmu_dir=fmu_dir, client=c, progress=False)
    assert (report.ran, report.errors) == (12, 0)
    rows = sw.read_results(tmp_path / "threads" / "results.csv")
    assert sorted(r["id"] for r in rows) == list(range(12))          # complete and unique
    assert all(r["error"] == "" for r in rows)
    setups = [r["setup"] for r in rows]
    assert setups.count("start") == 2                                 # loaded once per thread, then reset
    sw.run_sweep(s, tmp_path / "one", fmu_dir=fmu_dir, client=client, progress=False)
    one = {r["id"]: r for r in sw.read_results(tmp_path / "one" / "results.csv")}
    for r in rows:
        for key in ("parked", "position_error", "heading_error_deg", "time_to_park", "final_x", "final_y",
                    "final_deg", "brake_switches", "phases"):
            assert r[key] == one[r["id"]][key], (r["id"], key)


@pytest.mark.slow
def test_a_lost_scheduler_connection_stops_the_sweep_and_resume_runs_the_rest(client, fmu_dir, tmp_path):
    from dask.distributed import Client, LocalCluster

    s = sw.load_sweep(SMALL)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        def on_row(row):
            if len(_rows(tmp_path / "results.csv")) == 5:             # the connection breaks
                c.sync(c.scheduler_comm.comm.close)

        with pytest.raises(sw.SweepAborted) as err:
            sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=c, progress=False, on_row=on_row)
    text = str(err.value)
    assert "scheduler-connection-lost" in text and "--resume" in text and "\n" not in text
    first = _rows(tmp_path / "results.csv")
    assert 5 <= len(first) < 48 and all(r["error"] == "" for r in first)   # no error rows for the lost ones
    assert f"after {len(first)} of 48" in text and f"the {48 - len(first)} manoeuvres" in text
    report = sw.run_sweep(s, tmp_path, fmu_dir=fmu_dir, client=client, progress=False, resume=True)
    assert (report.already_done, report.ran, report.errors) == (len(first), 48 - len(first), 0)
    ids = [int(r["id"]) for r in _rows(tmp_path / "results.csv")]
    assert sorted(ids) == list(range(48))


class _Done:
    """A completed future in a given final state."""

    def __init__(self, status, exc=None, row=None):
        self.status, self._exc, self._row = status, exc, row

    def exception(self):
        return self._exc

    def result(self):
        if self._exc is not None:
            raise self._exc
        return self._row


def test_only_what_a_task_gave_is_a_row():
    from concurrent.futures import CancelledError

    report = sw.SweepReport(total=10, already_done=2, ran=3, errors=0, parked=0, wall_time=1.0,
                            results=Path("r.csv"), workers=1)
    m = _manoeuvre(7, (0.0, 1.0, 30.0))
    killed = sw._row_of(_Done("error", RuntimeError("worker died\nthree times")), m, report)
    assert killed["id"] == 7 and killed["error"] == "RuntimeError: worker died three times"
    assert sw._row_of(_Done("finished", row={"id": 7, "error": ""}), m, report) == {"id": 7, "error": ""}
    # reported done, then its worker was killed before the result was fetched: Dask runs it
    # again ("lost", "pending"), and that outcome is the row (CI once raised 'task status')
    for again in ("lost", "pending"):
        assert sw._row_of(_Done(again, row={"id": 7, "error": ""}), m, report) == {"id": 7, "error": ""}
    for exc in (CancelledError("manoeuvre-x-7"), OSError("in <TCP>: Stream is closed")):
        with pytest.raises(sw.SweepAborted, match=r"after 5 of 10 manoeuvres: manoeuvre 7 .*the 5 "):
            sw._row_of(_Done("cancelled", exc), m, report)
        with pytest.raises(sw.SweepAborted):
            sw._row_of(_Done("finished", exc), m, report)             # the result was lost on the way


# ------------------------------------------------------------------ the command line
def _cli(args, **kw):
    # its own process group, SIGINT as in a terminal: Ctrl-C there signals the whole group
    return subprocess.Popen([sys.executable, "-m", "mamr_cosim.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)


def _messages(err):
    """stderr without the progress bar."""
    parts = err.replace("\r", "\n").splitlines()
    return [p for p in parts if p.strip() and not re.search(r"\d+/\d+ \[", p)]


@pytest.mark.slow  # three CLI sweeps, each with its cluster; test_resume_after_an_interruption stays
def test_cli_ctrl_c_keeps_rows_and_resume_finishes(fmu_dir, tmp_path):
    out = tmp_path / "out"
    args = ["sweep", str(SMALL), "--out", str(out), "--workers", "2", "--fmu-dir", str(fmu_dir), "--no-plots"]
    p = _cli(args)
    deadline = time.time() + 60
    while time.time() < deadline:
        path = out / "results.csv"
        if path.exists() and len(path.read_text().splitlines()) > 6:
            break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)                     # Ctrl-C: the client and its worker processes
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert _messages(err) == [f"mamr-cosim: interrupted; every finished manoeuvre is in "
                              f"{out / 'results.csv'}; continue with --resume"], err
    first = _rows(out / "results.csv")
    assert 6 <= len(first) < 48
    p = _cli(args)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.strip().splitlines()[-1].startswith("mamr-cosim: error:")
    assert "--resume" in err and "Traceback" not in err
    p = _cli(args + ["--resume"])
    stdout, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert stdout.startswith(f"48 of 48 manoeuvres done ({48 - len(first)} now")
    ids = [int(r["id"]) for r in _rows(out / "results.csv")]
    assert sorted(ids) == list(range(48))
