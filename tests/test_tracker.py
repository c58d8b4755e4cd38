"""The tracker's control laws, each called alone on its state part."""

import pytest

from mamr_cosim.model import ControllerParams
from mamr_cosim.model import tracker as tr
from mamr_cosim.model.state import Adaptation, Estimates, LawMemory

P = ControllerParams()
H = 0.01


def test_modulation_passes_large_demands_and_pulses_small_ones_with_their_impulse():
    laws = LawMemory()
    assert tr.modulated(laws, H, 20.0, P.F_min, P.F_max) == P.F_max
    assert tr.modulated(laws, H, -3.0, P.F_min, P.F_max) == -3.0
    # 0.5 N below a 2 N dead zone: a 2 N pulse every 4th step (the demanded impulse on average)
    out = [tr.modulated(laws, H, 0.5, P.F_min, P.F_max) for _ in range(40)]
    assert set(out) == {0.0, P.F_min} and sum(out) == pytest.approx(0.5 * 40, abs=P.F_min)


def test_the_pivot_pd_follows_the_pivot_side_and_saturates_the_error():
    laws = LawMemory()
    F = tr.pivot_pd(laws, H, P, 1.0, P.F_reach_max, 0.2, 0.0)
    assert F == pytest.approx(P.Kp * (0.2 + P.pivot_band * H / P.pivot_integral_time))
    laws = LawMemory()
    F = tr.pivot_pd(laws, H, P, -1.0, P.F_reach_max, 2.0, 0.0)     # e_sat = pivot_error_max
    assert F == pytest.approx(-P.Kp * (P.pivot_error_max + P.pivot_band * H / P.pivot_integral_time))
    # the wheel's adapted cap bounds the force
    assert abs(tr.pivot_pd(LawMemory(), H, P, 1.0, 3.0, 2.0, 0.0)) == 3.0


def test_the_sliding_surface_integral_is_held_while_frozen():
    laws = LawMemory()
    S = tr.surface(laws, H, P, 0.1, 0.0, P.lambda1, frozen=False)
    assert laws.s_int == pytest.approx(0.1 * H)
    assert S == pytest.approx(P.lambda1 * (0.1 + 0.1 * H / P.slide_integral_time))
    tr.surface(laws, H, P, 0.1, 0.0, P.lambda1, frozen=True)
    assert laws.s_int == pytest.approx(0.1 * H)


def test_a_brake_engages_only_brake_dwell_after_the_last_engagement():
    laws = LawMemory(switched=1.0)
    # 10 ms after the last switch, right asked for while left is on: left stays, right waits
    assert tr.brake_dwell(laws, 1.01, P, False, True, True, False, False) == (True, False)
    # after brake_dwell the switch happens and is remembered
    assert tr.brake_dwell(laws, 1.0 + P.brake_dwell, P, False, True, True, False, False) == (False, True)
    assert laws.switched == 1.0 + P.brake_dwell


def test_the_halt_begins_where_the_predicted_stop_reaches_the_stop_point():
    v, a = 0.4, 4.0
    d = v * (v / (2 * a) + H)
    assert tr.stop_ahead(d + P.halt_margin, v, a, H, P.halt_margin)
    assert not tr.stop_ahead(d + P.halt_margin + 1e-3, v, a, H, P.halt_margin)


def test_the_drive_force_adapts_per_brake_state_and_stops_pushing_above_cruise():
    adapt = Adaptation(F_hat=P.F_slide, F_hat0=0.0)
    F = tr.drive_force(adapt, P, H, P.K2, 0.3, 0.2, True)
    assert F == pytest.approx(P.F_slide + P.K2 * 0.1)
    assert adapt.F_hat == pytest.approx(P.F_slide + P.K2 / P.adapt_time * 0.1 * H) and adapt.F_hat0 == 0.0
    # above v_max + OVERSPEED v_guard a demand to push is cut to 0 (braking demands stay)
    v = P.v_max + tr.OVERSPEED * P.v_guard + 0.01
    assert tr.drive_force(adapt, P, H, P.K2, 1.0, v, True) == 0.0
    before = adapt.F_hat
    assert tr.drive_force(adapt, P, H, P.K2, 0.5, 0.75, True) == pytest.approx(before + P.K2 * (0.5 - 0.75))


def test_halting_deceleration_is_learnt_only_from_a_halt_at_speed():
    adapt = Adaptation(a_hat=P.a_halt, halt_start=(0.0, 0.0, 0.5))
    tr.learn_halt(adapt, (0.05, 0.0, 0.0), P)
    assert adapt.a_hat == pytest.approx(0.5 ** 2 / (2 * 0.05)) and adapt.halt_start is None
    adapt = Adaptation(a_hat=P.a_halt, halt_start=(0.0, 0.0, P.v_coast))
    tr.learn_halt(adapt, (0.05, 0.0, 0.0), P)
    assert adapt.a_hat == P.a_halt


def test_rates_from_the_pose_and_a_held_frame():
    est, laws = Estimates(), LawMemory()
    tr.estimate_rates(est, laws, 0.0, 0.0, 0.0, H, 0.0)
    tr.estimate_rates(est, laws, 0.003, 0.0, 0.0, H, 0.0)
    assert est.u == pytest.approx(0.3) and est.fresh
    for _ in range(int(tr.HOLD_REST / H)):       # the same pose: held, then rest
        tr.estimate_rates(est, laws, 0.003, 0.0, 0.0, H, 0.0)
    assert not est.fresh and est.u == 0.0
