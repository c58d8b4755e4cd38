"""Motion-capture sensor: frame instants, latency, noise statistics, drops, state, FMU."""

import json
import math
import random
import statistics

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mamr_cosim.model import MocapSensor, ParameterError, SensorParams
from mamr_cosim.model.sensor import normal_triple


def _ramp(t):
    """A pose moving at constant rates (linear interpolation between samples is exact)."""
    return 0.5 * t + 1.0, -0.25 * t, 0.2 * t - 0.1


def _run(sensor, step, t_end, pose=_ramp):
    out = []
    for k in range(round(t_end / step) + 1):
        t = k * step
        out.append((t, sensor.update(t, *pose(t)), sensor.frame_time, sensor.frame_age(t)))
    return out


@pytest.mark.parametrize("step", [0.01, 0.001, 0.025])
def test_sample_and_hold_at_frame_instants(step):
    rate = 120.0
    for t, measured, t_frame, age in _run(MocapSensor(SensorParams(frame_rate=rate)), step, 2.0):
        k = math.floor(t * rate + 1e-9)
        assert t_frame == pytest.approx(k / rate, abs=1e-12)   # the latest frame at or before t
        assert measured == pytest.approx(_ramp(k / rate), abs=1e-12)
        assert age == pytest.approx(t - k / rate, abs=1e-12)
        assert 0.0 <= age < 1.0 / rate + 1e-12


def test_a_frame_rate_equal_to_the_step_passes_the_pose_through_exactly():
    s = MocapSensor(SensorParams(frame_rate=100.0))
    for t, measured, _, age in _run(s, 0.01, 1.0):
        assert measured == _ramp(t) or measured == pytest.approx(_ramp(t), abs=1e-15)
        assert age == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("latency", [0.0, 0.008, 0.02, 0.0137])
def test_latency_shows_the_pose_of_latency_seconds_before_the_frame(latency):
    rate = 120.0
    s = MocapSensor(SensorParams(frame_rate=rate, latency=latency))
    for t, measured, t_frame, age in _run(s, 0.01, 1.0):
        shown = max(t_frame - latency, 0.0)      # before the first pose: the first pose
        assert measured == pytest.approx(_ramp(shown), abs=1e-12)
        assert age == pytest.approx(t - t_frame + latency, abs=1e-12)
    # the history holds only what later frames can need
    assert len(s.get_state()[6]) <= math.ceil(latency / 0.01) + 2


def test_new_parameters_take_effect_from_the_next_frame():
    s = MocapSensor(SensorParams(frame_rate=100.0))
    s.update(0.0, *_ramp(0.0))
    s.update(0.01, *_ramp(0.01))
    s.params = SensorParams(frame_rate=100.0, latency=0.01)
    assert s.params.latency == 0.01
    assert s.update(0.02, *_ramp(0.02)) == pytest.approx(_ramp(0.01), abs=1e-12)
    assert s.frame_age(0.02) == pytest.approx(0.01, abs=1e-12)


def test_heading_is_interpolated_along_the_shorter_arc():
    s = MocapSensor(SensorParams(frame_rate=200.0, latency=0.005))
    s.update(0.0, 0.0, 0.0, math.pi - 0.01)
    s.update(0.01, 0.0, 0.0, -math.pi + 0.01)   # crossed +-pi
    assert abs(abs(s.theta) - math.pi) < 1e-12  # halfway: at pi, not at 0


def _noise_sample(seed, n=20000, **kw):
    s = MocapSensor(SensorParams(frame_rate=100.0, seed=seed, **kw))
    xs, ys, ths = [], [], []
    for k in range(n):
        s.update(k * 0.01, 1.0, 2.0, 0.5)
        xs.append(s.x - 1.0)
        ys.append(s.y - 2.0)
        ths.append(s.theta - 0.5)
    return xs, ys, ths


def test_noise_has_the_set_standard_deviations_and_no_bias():
    n = 20000
    xs, ys, ths = _noise_sample(7, n, noise_xy=0.0005, noise_theta=0.005)
    for values, sigma in ((xs, 0.0005), (ys, 0.0005), (ths, 0.005)):
        assert abs(statistics.fmean(values)) < 4 * sigma / math.sqrt(n)
        assert statistics.pstdev(values) == pytest.approx(sigma, rel=0.03)
    assert abs(statistics.correlation(xs, ys)) < 0.03


def test_noise_is_reproducible_by_seed_and_independent_of_the_step():
    a = _noise_sample(3, 500, noise_xy=0.001)
    assert a == _noise_sample(3, 500, noise_xy=0.001)
    assert a != _noise_sample(4, 500, noise_xy=0.001)
    # frame k draws the same numbers whatever the communication step
    fine = MocapSensor(SensorParams(frame_rate=100.0, seed=3, noise_xy=0.001))
    coarse = MocapSensor(SensorParams(frame_rate=100.0, seed=3, noise_xy=0.001))
    for k in range(1000):
        fine.update(k * 0.001, 1.0, 2.0, 0.5)
        if k % 20 == 0:
            coarse.update(k * 0.001, 1.0, 2.0, 0.5)
            assert (coarse.x, coarse.y) == (fine.x, fine.y)
            assert coarse.frame_time == fine.frame_time


@pytest.mark.parametrize("seed", [0, 1, 7, 2 ** 31 - 1])
@pytest.mark.parametrize("primed", [False, True])
def test_normal_triple_is_three_calls_of_random_gauss_bit_for_bit(seed, primed):
    ours, ref = random.Random(seed), random.Random(seed)
    if primed:                  # start with a deviate kept in gauss_next
        ours.gauss(0.0, 1.0)
        ref.gauss(0.0, 1.0)
    got, expected = [], []
    for _ in range(3000):
        got.extend(normal_triple(ours, ours.random))
        expected.extend(ref.gauss(0.0, 1.0) for _ in range(3))
        assert ours.getstate() == ref.getstate()
    assert [math.copysign(1.0, v) for v in got] == [math.copysign(1.0, v) for v in expected]
    assert got == expected


def test_the_noise_of_a_frame_is_the_standard_librarys_gauss_draws():
    """Each frame draws random() (dropped?) then gauss three times: x, y, heading."""
    s = MocapSensor(SensorParams(frame_rate=100.0, seed=21, noise_xy=0.01, noise_theta=0.1,
                                 drop_probability=0.2))
    ref = random.Random(21)
    shown = (1.0, 2.0, 0.5)
    for k in range(2000):
        s.update(k * 0.01, 1.0, 2.0, 0.5)
        lost = ref.random() < 0.2
        nx, ny, nth = ref.gauss(0.0, 1.0), ref.gauss(0.0, 1.0), ref.gauss(0.0, 1.0)
        if not lost or k == 0:
            shown = (1.0 + 0.01 * nx, 2.0 + 0.01 * ny, 0.5 + 0.1 * nth)
        assert (s.x, s.y, s.theta) == shown
        assert tuple(s.get_state()[7]) == ref.getstate()


def test_dropped_frames_keep_the_previous_value_at_the_set_rate():
    p = 0.3
    s = MocapSensor(SensorParams(frame_rate=100.0, drop_probability=p, seed=11))
    n, held_old = 5000, 0
    for k in range(n):
        t = k * 0.01
        before = (s.x, s.y, s.theta)
        s.update(t, *_ramp(t))
        if s.frame_time < t - 1e-12:            # this frame was lost
            held_old += 1
            assert (s.x, s.y, s.theta) == before
            assert s.frame_age(t) >= 0.01 - 1e-12
        else:
            x, y, theta = _ramp(t)
            assert (s.x, s.y) == pytest.approx((x, y), abs=1e-12)
            assert math.remainder(s.theta - theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert held_old == s.frames_dropped
    # binomial: mean n p, standard deviation sqrt(n p (1 - p)) = 32
    assert abs(s.frames_dropped - n * p) < 4 * math.sqrt(n * p * (1 - p))


def test_state_round_trip_through_json_continues_bit_for_bit():
    params = SensorParams(frame_rate=120.0, latency=0.008, noise_xy=3e-4, noise_theta=2e-3,
                          drop_probability=0.05, seed=5)
    a = MocapSensor(params)
    _run(a, 0.01, 0.37)
    saved = json.loads(json.dumps(a.get_state()))
    expected = [(t, a.update(t, *_ramp(t)), a.frame_age(t)) for t in (0.38 + 0.01 * k for k in range(60))]
    b = MocapSensor(params)
    b.set_state(saved)
    got = [(t, b.update(t, *_ramp(t)), b.frame_age(t)) for t in (0.38 + 0.01 * k for k in range(60))]
    assert got == expected
    assert b.frames_dropped == a.frames_dropped


@pytest.mark.parametrize("name,value,fragment", [
    ("frame_rate", 0.0, "parameter frame_rate must be positive"),
    ("latency", -0.001, "parameter latency must be zero or positive"),
    ("noise_xy", float("nan"), "parameter noise_xy must be a finite number"),
    ("drop_probability", 1.0, r"parameter drop_probability must be in \[0, 1\)"),
    ("seed", 1.5, "parameter seed must be an integer"),
])
def test_parameters_are_validated(name, value, fragment):
    with pytest.raises(ParameterError, match=fragment):
        SensorParams(**{name: value})


def test_time_must_not_go_back():
    s = MocapSensor()
    s.update(0.1, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="went back"):
        s.update(0.05, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------- the FMU
RIG = {"frame_rate": 120.0, "latency": 0.008, "noise_xy": 3e-4, "noise_theta": 2e-3,
       "drop_probability": 0.02, "seed": 9}


@pytest.fixture(scope="module")
def sensor_fmu(fmu_dir):
    return fmu_dir / "MocapSensor.fmu"


def test_sensor_fmu_validates_and_declares_its_variables(sensor_fmu):
    from fmpy import read_model_description

    from mamr_cosim.fmu.build import validate

    assert validate(sensor_fmu) == []
    md = {v.name: v for v in read_model_description(str(sensor_fmu)).modelVariables}
    assert {n for n, v in md.items() if v.causality == "input"} == {"x_true", "y_true", "theta_true"}
    assert {n for n, v in md.items() if v.causality == "output"} == {"x", "y", "theta", "frame_age",
                                                                     "frames_dropped"}
    assert md["frame_rate"].unit == "Hz" and float(md["frame_rate"].start) == 120.0
    assert md["theta"].unit == "rad" and md["seed"].type == "Integer"
    assert all(v.description for v in md.values())


def _fmu_run(path, params, steps, k0=0, state=None):
    from mamr_cosim.cosim.fmi import FmuUnit

    u = FmuUnit(path, "sensor")
    u.start(0.0, params)
    u.bind(["x_true", "y_true", "theta_true"], ["x", "y", "theta", "frame_age", "frames_dropped"])
    if state is not None:
        u.set_state(state)
    out = []
    for k in range(k0, k0 + steps):
        t = k * 0.01
        u.set_inputs(list(_ramp(t)))
        u.do_step(t, 0.01)
        out.append(u.get_outputs())
    saved = u.get_state()
    u.stop()
    return out, saved


def test_sensor_fmu_gives_the_model_values_and_restores_its_state(sensor_fmu):
    out, _ = _fmu_run(sensor_fmu, dict(RIG), 80)
    model = MocapSensor(SensorParams(**RIG))
    for k, row in enumerate(out):
        t = k * 0.01
        assert row[:3] == list(model.update(t, *_ramp(t)))
        assert row[3] == pytest.approx(model.frame_age(t), abs=1e-15)
        assert row[4] == model.frames_dropped
    first, saved = _fmu_run(sensor_fmu, dict(RIG), 40)
    rest, _ = _fmu_run(sensor_fmu, {}, 40, 40, saved)     # a fresh default instance
    assert first + rest == out


# ---------------------------------------------------------------- in the closed loop
def _loop(fmus, sensor_fmu, sensor_params, t_stop=25.0, sensor_unit=None):
    from mamr_cosim.runner import build_execution, run_parameters
    from mamr_cosim.scenarios import get_scenario
    from mamr_cosim.system import SystemDescription, with_sensor

    system = SystemDescription(plant=fmus["plant"], controller=fmus["controller"])
    if sensor_params is not None:
        system = with_sensor(system, sensor_unit or sensor_fmu, sensor_params)
        assert system.order == ("sensor", "controller", "plant")
    params = run_parameters(get_scenario("exp1").runs[0], system)
    result = build_execution(system).run(t_stop, params, stop_when="controller.parked")
    return {c: result.column(c) for c in ("time", "plant.x", "plant.y", "plant.theta", "controller.parked")}


def test_a_pass_through_sensor_in_the_loop_changes_nothing_bit_for_bit(fmus, sensor_fmu):
    """100 Hz frames at the 10 ms step, no latency, no noise: the loop of two FMUs exactly."""
    direct = _loop(fmus, sensor_fmu, None)
    sensed = _loop(fmus, sensor_fmu, {"frame_rate": 100.0})
    assert direct["controller.parked"][-1] == 1
    for c in direct:
        assert list(sensed[c]) == list(direct[c]), c


def test_sensor_latency_and_noise_change_the_path_reproducibly(fmus, sensor_fmu):
    rig = _loop(fmus, sensor_fmu, dict(RIG), t_stop=6.0)
    again = _loop(fmus, sensor_fmu, dict(RIG), t_stop=6.0)
    direct = _loop(fmus, sensor_fmu, None, t_stop=6.0)
    assert list(rig["plant.x"]) == list(again["plant.x"])
    n = min(len(rig["time"]), len(direct["time"]))
    dpos = max(math.hypot(a - b, c - d) for a, b, c, d in zip(
        rig["plant.x"][:n], direct["plant.x"][:n], rig["plant.y"][:n], direct["plant.y"][:n], strict=True))
    assert dpos > 1e-4


def test_sensor_fmu_shows_its_inputs_start_values_before_the_first_step(sensor_fmu):
    """A Jacobi-coupled controller's first step sees these: set them to the start pose."""
    from mamr_cosim.cosim.fmi import FmuUnit

    u = FmuUnit(sensor_fmu, "sensor")
    u.start(0.0, {"x_true": 1.0, "y_true": 2.0, "theta_true": 0.5, "latency": 0.01})
    u.bind(["x_true", "y_true", "theta_true"], ["x", "y", "theta", "frame_age"])
    try:
        assert u.get_outputs() == [1.0, 2.0, 0.5, 0.0]
    finally:
        u.stop()


def test_in_process_sensor_unit_gives_the_fmu_run_bit_for_bit(fmus, sensor_fmu):
    from mamr_cosim.parking.model_units import ModelSensorUnit

    fmu = _loop(fmus, sensor_fmu, dict(RIG), t_stop=8.0)
    model = _loop(fmus, sensor_fmu, dict(RIG), t_stop=8.0, sensor_unit=ModelSensorUnit())
    for c in fmu:
        assert list(model[c]) == list(fmu[c]), c
    from fmpy import read_model_description

    md = {v.name: (v.causality, v.type, v.unit or "") for v in
          read_model_description(str(sensor_fmu)).modelVariables}
    unit = {n: (v.causality, v.type, v.unit) for n, v in ModelSensorUnit().variables().items()}
    assert unit == md


def test_in_process_sensor_unit_refuses_unknown_names_and_bad_values():
    from mamr_cosim.errors import ConfigError
    from mamr_cosim.parking.model_units import ModelSensorUnit

    u = ModelSensorUnit()
    with pytest.raises(ConfigError, match="unit 'sensor' has no parameter named 'rate'"):
        u.start(0.0, {"rate": 100.0})
    with pytest.raises(ConfigError, match="parameter latency must be zero or positive"):
        u.start(0.0, {"latency": -1.0})
    u.start(0.0, {"x_true": 1.0})
    with pytest.raises(ConfigError, match="has no output named 'x_true'"):
        u.bind(["x_true"], ["x_true"])


@settings(max_examples=60, deadline=None)
@given(rate=st.floats(20.0, 500.0), latency=st.floats(0.0, 0.03), drop=st.floats(0.0, 0.5),
       steps=st.lists(st.floats(0.001, 0.05), min_size=1, max_size=60), seed=st.integers(0, 2 ** 31))
def test_frame_age_is_latency_plus_time_since_a_frame_taken_by_now(rate, latency, drop, steps, seed):
    s = MocapSensor(SensorParams(frame_rate=rate, latency=latency, drop_probability=drop, seed=seed,
                                 noise_xy=1e-3, noise_theta=1e-2))
    t = 0.0
    for h in steps:
        s.update(t, *_ramp(t))
        age = s.frame_age(t)
        assert age >= latency - 1e-9
        assert s.frame_time <= t + 1e-9 / rate
        if drop == 0.0:
            assert age < latency + 1.0 / rate + 1e-9
        assert all(math.isfinite(v) for v in (s.x, s.y, s.theta)) and -math.pi < s.theta <= math.pi
        t += h


def test_the_rigid_body_point_off_the_centre_of_mass_is_what_the_sensor_reports():
    # a rigid body's pivot point is where its markers put it, not the centre of mass
    s = MocapSensor(SensorParams(frame_rate=100.0, body_x=0.03, body_y=-0.02))
    th = math.radians(90.0)
    x, y, t = s.update(0.0, 1.0, 2.0, th)
    assert (x, y, t) == (pytest.approx(1.0 + 0.02), pytest.approx(2.0 + 0.03), th)
    # the default is the centre of mass itself, exactly
    assert MocapSensor(SensorParams(frame_rate=100.0)).update(0.0, 1.0, 2.0, th) == (1.0, 2.0, th)
