"""Tracker on synthetic tracks: crossings, occlusion gaps, flicker, duplicates."""

import numpy as np

from stature.tracker import UNMATCHED, Tracker, box_iou, overlap_ratio


def _person(x_m, y_m, height_px=None):
    """A box and a ground position for someone at ground (x, y): a toy camera where the image x is
    100 px per metre at y=5 and boxes shrink with depth."""
    scale = 500.0 / y_m
    u = 320 + x_m * scale
    v = 100 + 600 / y_m
    h = height_px or 1.7 * scale
    return np.array([u - 0.15 * h, v - h, u + 0.15 * h, v]), np.array([x_m, y_m])


def _run(tracker, frames):
    out = []
    for f, people in enumerate(frames):
        if not people:
            tracker.update(f, np.zeros((0, 4)), np.zeros((0, 2)), 0.6)
            out.append([])
            continue
        boxes, pos = zip(*people)
        keys = tracker.update(f, np.array(boxes), np.array(pos), 0.6)
        out.append([tracker.public_id(k) for k in keys])
    return out


def test_two_people_crossing_keep_their_ids_through_occlusion():
    t = Tracker(min_hits=3, max_gap=20)
    frames = []
    for f in range(80):
        a = _person(-2.0 + 0.05 * f, 4.0)  # near, walking right
        b = _person(2.0 - 0.05 * f, 6.0)  # far, walking left
        hidden = 35 <= f <= 45  # the far one disappears behind the near one
        frames.append([a] if hidden else [a, b])
    ids = _run(t, frames)
    tracks = t.finish()
    assert [tr.id for tr in tracks] == [1, 2]
    near = {row[0] for row in ids[3:]}
    far = {row[1] for row in ids[3:] if len(row) == 2}
    assert near == {ids[3][0]} and far == {ids[3][1]} and near != far


def test_flicker_never_confirmed_and_tentative_ids_unmatched():
    t = Tracker(min_hits=3)
    frames = [[_person(0, 5)] if f % 2 == 0 else [] for f in range(20)]
    ids = _run(t, frames)
    assert all(i == UNMATCHED for row in ids for i in row)
    assert t.finish() == []


def test_confirmation_after_min_hits_and_drop_after_gap():
    t = Tracker(min_hits=3, max_gap=5)
    frames = [[_person(0.02 * f, 5)] for f in range(10)] + [[] for _ in range(10)] + \
             [[_person(0.4, 5)] for _ in range(5)]
    ids = _run(t, frames)
    assert ids[0] == [UNMATCHED] and ids[1] == [UNMATCHED] and ids[2] == [1] and ids[9] == [1]
    assert ids[-1] == [2]  # a gap longer than max_gap: a new track
    assert [tr.id for tr in t.finish()] == [1, 2]


def test_duplicate_box_is_suppressed():
    t = Tracker(min_hits=1)
    for f in range(5):
        box, pos = _person(0.03 * f, 5)
        inner = box + np.array([2, 10, -2, -30])
        keys = t.update(f, np.array([box, inner]), np.array([pos, pos + 0.05]), 0.6)
    assert keys[1] == UNMATCHED
    assert len(t.finish()) == 1


def test_missing_position_matches_by_overlap():
    t = Tracker(min_hits=1)
    box, pos = _person(0, 5)
    t.update(0, box[None], pos[None], 0.6)
    keys = t.update(1, (box + 1)[None], np.array([[np.nan, np.nan]]), 0.6)
    assert t.public_id(keys[0]) == 1
    keys = t.update(2, np.array([[0, 0, 10, 10]]), np.array([[np.nan, np.nan]]), 0.6)
    assert keys[0] == UNMATCHED  # no position and no overlap: not a new person either


def test_box_overlaps():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[5, 0, 15, 10], [2, 2, 4, 4], [20, 20, 30, 30]])
    np.testing.assert_allclose(box_iou(a, b), [[1 / 3, 0.04, 0]])
    np.testing.assert_allclose(overlap_ratio(a, b), [[0.5, 1.0, 0]])


def test_unreliable_detections_hold_the_track_on_its_prediction():
    t = Tracker(min_hits=1)
    for f in range(10):
        box, pos = _person(0.05 * f, 5)
        t.update(f, box[None], pos[None], 0.6)
    box, pos = _person(0.5, 5)
    keys = t.update(10, box[None], (pos + [0.0, 0.4])[None], 0.9, reliable=[False])
    assert t.public_id(keys[0]) == 1
    assert abs(t.tracks[0].pos[1] - 5.0) < 0.02  # the rough position did not move it
    keys = t.update(11, box[None], pos[None], 0.6, reliable=[False])
    other, other_pos = _person(-2.0, 7)
    keys = t.update(12, other[None], other_pos[None], 0.6, reliable=[False])
    assert keys[0] == UNMATCHED  # starts no track


def test_fragments_of_one_walker_are_joined():
    t = Tracker(min_hits=2, max_gap=3)
    frames = [[_person(-1.0 + 0.05 * f, 5)] for f in range(20)] + [[] for _ in range(10)] + \
             [[_person(-1.0 + 0.05 * f, 5)] for f in range(30, 50)] + \
             [[_person(3.0, 9.0)] for _ in range(10)]  # someone else, elsewhere
    _run(t, frames)
    assert [tr.id for tr in t.finish()] == [1, 2, 3]
    assert t.fragments(max_gap=15) == {2: 1}
    assert t.fragments(max_gap=5) == {}
