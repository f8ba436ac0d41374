"""The frame rate from the walkers' speeds (stature.frame_rate): which rate, and when it is taken."""

import numpy as np

from stature.frame_rate import TYPICAL_WALK_MPS, WalkersRate, from_walkers, to_measure_at


def test_walkers_read_too_fast_tell_the_real_rate_and_still_people_do_not_count():
    # a 7 fps sequence read as 25 fps: people walking 1.2-1.4 m/s read 25/7 times as fast
    walkers = [np.full(40, v * 25 / 7) for v in (1.2, 1.3, 1.4)]
    still = [np.zeros(200), np.zeros(90)]
    est = from_walkers(walkers + still, 25.0)
    assert est.walkers == 3
    assert abs(est.fps - 7.0) < 0.05
    assert abs(est.median_speed_mps - 1.3 * 25 / 7) < 1e-9


def test_no_rate_without_a_walking_track_of_enough_frames():
    assert from_walkers([np.zeros(100), np.zeros(50)], 25.0) is None
    assert from_walkers([np.full(9, 1.3)], 25.0) is None  # too few used frames to say
    assert from_walkers([], 25.0) is None


def test_a_rate_far_from_the_walkers_is_replaced_only_where_not_given():
    far = WalkersRate(fps=7.04, walkers=3, median_speed_mps=TYPICAL_WALK_MPS * 25 / 7.04)
    assert to_measure_at(25.0, "given", far) is None  # the user's rate is kept
    assert to_measure_at(25.0, "assumed", far) == 7.0
    assert to_measure_at(25.0, "container", far) == 7.0
    assert to_measure_at(25.0, "assumed", None) is None


def test_an_assumed_rate_yields_sooner_than_a_containers():
    one = WalkersRate(fps=14.0, walkers=1, median_speed_mps=2.3)  # 25 / 14 = 1.8 times off, one walker
    assert to_measure_at(25.0, "assumed", one) == 14.0
    assert to_measure_at(25.0, "container", one) is None  # a container's rate needs 3 walkers and 2x
    three = WalkersRate(fps=14.0, walkers=3, median_speed_mps=2.3)
    assert to_measure_at(25.0, "container", three) is None
    assert to_measure_at(25.0, "container", WalkersRate(fps=11.0, walkers=3, median_speed_mps=2.9)) == 11.0
    # within the factor: vtest.avi's container says 10 fps, its walkers 9.8
    assert to_measure_at(10.0, "container", WalkersRate(fps=9.8, walkers=40, median_speed_mps=1.33)) is None
    assert to_measure_at(25.0, "assumed", WalkersRate(fps=20.0, walkers=5, median_speed_mps=1.6)) is None
