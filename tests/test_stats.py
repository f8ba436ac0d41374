"""Standing height and honest intervals from simulated per-frame heights (gait dips, noise, gaps)."""

import numpy as np
import pytest

from stature.stats import stride_free_heights, summarise_height

TRUE = 1.75


def _walker(rng, n=150, dip=0.04, noise=0.005, period=13.0, gaps=0.1, shape="cosine"):
    f = np.arange(n)
    frac = (f / period + rng.uniform()) % 1.0
    if shape == "cosine":
        d = dip * (1 - np.cos(2 * np.pi * frac)) / 2
    else:  # inverted pendulum: smooth peaks at mid-stance, cusps at double support
        leg = 0.9
        th = np.arccos(1 - dip / leg) * (2 * frac - 1)
        d = leg * (1 - np.cos(th))
    h = TRUE - d + rng.normal(0, noise, n)
    keep = rng.uniform(size=n) > gaps
    return f[keep], h[keep]


@pytest.mark.parametrize("shape", ["cosine", "pendulum"])
def test_walker_reports_the_step_peak_not_the_mean(shape):
    rng = np.random.default_rng(0)
    f, h = _walker(rng, shape=shape)
    s = summarise_height(f, h, fps=25.0, m_per_px=0.008)
    assert s.mode == "walking"
    assert abs(s.height_m - TRUE) < 0.003
    assert abs(np.mean(h) - TRUE) > 0.01  # what a plain mean would have said
    assert s.step_frames == pytest.approx(13.0, abs=1.0)
    assert 0.03 < s.gait_dip_m < 0.05
    assert s.interval_m[0] < TRUE < s.interval_m[1]


def test_standing_person_is_the_mean_robust_to_outliers():
    rng = np.random.default_rng(1)
    h = TRUE + rng.normal(0, 0.004, 80)
    h[[5, 40]] = [1.60, 1.95]
    s = summarise_height(np.arange(80), h, fps=25.0, m_per_px=0.008)
    assert s.mode == "standing"
    assert abs(s.height_m - TRUE) < 0.002
    assert s.gait_dip_m is None


@pytest.mark.parametrize("noise,n", [(0.003, 60), (0.008, 150)])
def test_interval_of_the_spread_covers_about_95_percent(noise, n):
    rng = np.random.default_rng(2)
    hits = []
    for _ in range(150):
        f, h = _walker(rng, n=n, dip=rng.uniform(0.03, 0.05), noise=noise, period=rng.uniform(11, 15))
        s = summarise_height(f, h, fps=25.0, m_per_px=0.0, gait_model_frac=0.0)
        hits.append(s.interval_m[0] <= TRUE <= s.interval_m[1])
    assert 0.88 <= np.mean(hits) <= 0.995


def test_components_add_in_quadrature():
    rng = np.random.default_rng(3)
    f, h = _walker(rng, noise=0.0005, dip=0.0, gaps=0.0)
    s = summarise_height(f, h, fps=25.0, m_per_px=0.01, calibration_sigma_m=0.006, systematic_px=0.4)
    c = s.components_m
    assert c["pixel"] == pytest.approx(0.004) and c["calibration"] == pytest.approx(0.006)
    assert s.sigma_m == pytest.approx(np.sqrt(sum(v * v for v in c.values())))
    lo, hi = s.interval_m
    assert hi - s.height_m == pytest.approx(s.height_m - lo)
    assert hi - lo == pytest.approx(2 * 1.959964 * s.sigma_m)


def test_few_frames_and_no_frames():
    s = summarise_height([3, 4, 9], [1.74, 1.76, 1.75], fps=25.0, m_per_px=0.008)
    assert s.mode == "few" and s.height_m == pytest.approx(1.75) and s.n_frames == 3
    assert s.interval_m[1] - s.interval_m[0] > 0.02  # three frames: wide
    with pytest.raises(ValueError):
        summarise_height([], [], fps=25.0, m_per_px=0.008)
    with pytest.raises(ValueError):
        summarise_height([1, 2], [np.nan, np.nan], fps=25.0, m_per_px=0.008)


def _walker_towards_camera(rng, n=150, period=13.0, dh_per_m=-0.25, noise_m=0.03, stride=True):
    """Heights of a walker heading for the camera whose lowest point is the nearest shoe: the
    stance foot stays put while the body passes over it, then the swing foot leads, so the lead
    is a triangle wave, zero at mid-stance and half a step (0.35 m) at double support; it makes
    the height read taller (``dh_per_m`` < 0: farther reads shorter); the head itself dips 4 cm at
    double support. Returns frames, heights, ground distances, dh_per_m."""
    f = np.arange(n)
    frac = (f / period + 0.3) % 1.0
    under_head = 12.0 - 1.3 / 25.0 * f  # metres from the camera, walking towards it
    ahead = 0.35 * (1 - np.abs(1 - 2 * frac)) if stride else 0.0  # double support at frac 0.5
    dip = 0.04 * (np.abs(np.sin(np.pi * frac)) ** 2) if stride else 0.0
    sole = under_head - ahead + rng.normal(0, noise_m, n)
    h = TRUE - dip + dh_per_m * (sole - under_head) + rng.normal(0, 0.003, n)
    return f, h, sole, np.full(n, dh_per_m)


def test_stride_pull_on_the_sole_is_taken_out():
    for seed in range(4):
        rng = np.random.default_rng(seed)
        f, h, ground, slope = _walker_towards_camera(rng)
        plain = summarise_height(f, h, fps=25.0, m_per_px=0.008)
        assert plain.height_m - TRUE > 0.03  # the double-support frames read tall
        fixed = summarise_height(f, stride_free_heights(f, h, ground, slope, plain.step_frames), fps=25.0,
                                 m_per_px=0.008, step_frames_hint=plain.step_frames)
        assert abs(fixed.height_m - TRUE) < 0.01


def test_no_stride_swing_leaves_heights_alone():
    changes = []
    for seed in range(50):
        rng = np.random.default_rng(10 + seed)
        f, h, ground, slope = _walker_towards_camera(rng, stride=False, noise_m=0.05)
        changes.append(np.mean(stride_free_heights(f, h, ground, slope, 13.0) - h))
    changes = np.abs(changes)
    assert np.mean(changes > 0) <= 0.15  # noise taken for a swing now and then ...
    assert changes.mean() < 0.001 and changes.max() < 0.008  # ... and then it moves heights little


def test_walker_crossing_the_view_is_not_corrected():
    """A swing in the sole's distance of someone walking across the line of sight is the near
    foot lifting, not a lead: no correction (``along`` = 0); half of it at 60 degrees."""
    rng = np.random.default_rng(3)
    f, h, ground, slope = _walker_towards_camera(rng)
    full = stride_free_heights(f, h, ground, slope, 13.0)
    assert np.abs(stride_free_heights(f, h, ground, slope, 13.0, along=np.zeros(len(f))) - h).max() == 0
    half = stride_free_heights(f, h, ground, slope, 13.0, along=np.full(len(f), 0.5))
    np.testing.assert_allclose(half - h, (full - h) / 2, atol=1e-12)


def _walker_record(speed_mps: float, cut_top_above: float | None, true_m: float = 1.80, dip_m: float = 0.04):
    """A walker's per-frame rows at 25 fps (steps of 12.5 frames, the head dipping ``dip_m`` at
    double support); frames whose momentary height is within ``cut_top_above`` of the standing
    height are cut by the frame's top (the head above it)."""
    from stature.result import FrameRow, PersonRecord

    rng = np.random.default_rng(3)
    rec = PersonRecord()
    for f in range(150):
        h = true_m - 0.5 * dip_m * (1 - np.cos(2 * np.pi * f / 12.5)) + rng.normal(0, 0.002)
        cut = cut_top_above is not None and h > true_m - cut_top_above
        rec.add(FrameRow(f, np.array([0.0, 0.0 if cut else 5.0, 50.0, 200.0]), np.zeros(2), np.zeros(2), h,
                         not cut, "cut by edge" if cut else "", 0.009, 0.002, 0.9, speed_mps,
                         float("nan"), float("nan"), float("nan"), 1.0, cut))
    return rec


def test_a_walker_whose_head_leaves_the_top_at_mid_stance_is_measured_from_the_dips_and_said_so():
    """A low camera tilted down: a walker's head goes above the frame's top at every mid-stance and
    comes back at double support, so only the lower phase is measured (fresh seed 31: 1.768 m read
    1.732, interval missed). Frames cut by the top among the used ones: the height is taken half
    the gait dip up, with half the dip in its 1-sigma. Walkers cut otherwise, or people standing,
    are left as they are."""
    from stature.people import peaks_cut_by_top, summarise_people

    for cut in (0.02, 0.035):  # the step peaks fitted to the lower phase; too few frames for steps
        censored = _walker_record(1.2, cut_top_above=cut)
        assert peaks_cut_by_top(censored)
        plain = summarise_height(censored.frames, censored.heights, 25.0, 0.009, calibration_sigma_m=0.002)
        assert plain.height_m < 1.80 - 0.02 and plain.interval_m[1] < 1.80  # short, and not covered
        person = summarise_people({1: censored}, {1: [1]}, 25.0, min_seen=5)[0]
        assert abs(person["height_m"] - 1.80) < 0.02 and person["interval_m"][0] <= 1.80 <= person["interval_m"][1]
        assert "censored" in person["components_m"]
    assert not peaks_cut_by_top(_walker_record(1.2, cut_top_above=None))  # seen whole: nothing changes
    assert not peaks_cut_by_top(_walker_record(0.0, cut_top_above=0.012))  # not walking: no gait dip


def test_a_walker_with_too_few_frames_for_a_step_rhythm_is_taken_half_a_dip_up():
    """A walker seen in 13 usable frames at 8.3 fps (about 5 a step: no rhythm to fit) caught the
    head at every phase of the step, so their mean lies half the gait dip under their standing
    height (rendered, every third frame: 1.68 m read 1.661, the interval not covering). Taken half
    a dip up, with part of it in the interval as ``gait_unresolved``; someone standing as long is
    left as they are."""
    from stature.people import summarise_people
    from stature.result import FrameRow, PersonRecord

    def record(speed_mps, dip_m, seed):
        rng = np.random.default_rng(seed)
        phase = rng.uniform(0, 2 * np.pi)
        rec = PersonRecord()
        for f in range(13):
            h = 1.68 - 0.5 * dip_m * (1 - np.cos(2 * np.pi * f / 5.1 + phase)) + rng.normal(0, 0.003)
            rec.add(FrameRow(f, np.array([0.0, 5.0, 50.0, 200.0]), np.zeros(2), np.zeros(2), h, True, "", 0.009,
                             0.002, 0.9, speed_mps, float("nan"), float("nan"), float("nan"), 1.0, False))
        return rec

    for seed in range(5):
        walker = record(1.0, 0.04, seed)
        plain = summarise_height(walker.frames, walker.heights, 8.3, 0.009, calibration_sigma_m=0.002)
        assert plain.mode != "walking" and plain.height_m < 1.68 - 0.01  # short by about half the dip
        person = summarise_people({1: walker}, {1: [1]}, 8.3, min_seen=5)[0]
        assert abs(person["height_m"] - 1.68) < 0.01, seed
        assert person["interval_m"][0] <= 1.68 <= person["interval_m"][1] and "gait_unresolved" in person["components_m"]
        still = record(0.0, 0.0, seed)
        standing = summarise_people({1: still}, {1: [1]}, 8.3, min_seen=5)[0]
        assert abs(standing["height_m"] - 1.68) < 0.004 and "gait_unresolved" not in standing["components_m"]
