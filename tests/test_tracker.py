"""Tracker on synthetic tracks: crossings, occlusion gaps, flicker, duplicates."""

import numpy as np

from stature.tracker import EXIT_MARGIN, UNMATCHED, Track, Tracker, at_image_side, box_iou, overlap_ratio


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


def test_a_fragment_picked_up_a_few_metres_off_is_joined_within_the_join_gate():
    """Far from the camera a few pixels of sole are metres of ground, and a camera we are given may
    be off in scale: a track picked up 2.5 m from where the lost one was heading, 2 frames later,
    continues it (JOIN_GATE); 5.5 m off it is someone else."""
    for off, joined in ((2.5, {2: 1}), (5.5, {})):
        t = Tracker(min_hits=2, max_gap=1)
        frames = [[_person(-1.0 + 0.05 * f, 9)] for f in range(20)] + [[], []] + \
                 [[_person(-1.0 + 0.05 * f + off, 9)] for f in range(22, 40)]
        _run(t, frames)
        assert [tr.id for tr in t.finish()] == [1, 2]
        assert t.fragments(max_gap=15) == joined


def test_a_later_track_further_off_than_a_walker_gets_in_the_gap_is_someone_else():
    """With ``max_step`` (what a walker covers a frame) a start may lie the join gate plus that
    far per frame of the gap from where the track ended. A track standing still, lost for 50
    frames: picked up 4 m away (within 4 m + 50 x 0.04) it continues; 7 m away it is someone else,
    however alike (the gate widened by 4 % a frame reached 9 m after 50 frames: on the CCTV
    stand-in such joins gave a walker's id to a pair 6-10 m away, 2-3 s later)."""
    for off, joined in ((4.0, {2: 1}), (7.0, {})):
        t = Tracker(min_hits=2, max_gap=3)
        frames = [[_person(0.0, 9)] for _ in range(20)] + [[] for _ in range(50)] + \
                 [[_person(off, 9)] for _ in range(20)]
        _run(t, frames)
        assert [tr.id for tr in t.finish()] == [1, 2]
        assert t.fragments(max_gap=100, max_step=0.04) == joined


def test_someone_who_walked_out_of_view_and_back_is_a_new_person():
    """Out at the image's right side and in again there 10 frames later: two people (ground truths
    count them so, and a look-alike could be anyone); the same gap inside the view is joined."""
    out_and_back = [[_person(1.0 + 0.05 * f, 5)] for f in range(40)] + [[] for _ in range(10)] + \
                   [[_person(3.0 - 0.05 * f, 5)] for f in range(20)]
    t = Tracker(min_hits=2, max_gap=3)
    _run(t, out_and_back)
    assert [tr.id for tr in t.finish()] == [1, 2]
    assert t.tracks == [] and t.ended[0].box[2] >= 640 * (1 - EXIT_MARGIN)  # last seen at the side
    assert t.fragments(max_gap=15) == {2: 1}  # without the image's size: one person
    assert t.fragments(max_gap=15, frame_size=(640, 480)) == {}
    hidden = Tracker(min_hits=2, max_gap=3)  # the walker of the test above, hidden mid-view
    _run(hidden, [[_person(-1.0 + 0.05 * f, 5)] for f in range(20)] + [[] for _ in range(10)]
         + [[_person(-1.0 + 0.05 * f, 5)] for f in range(30, 50)])
    hidden.finish()
    assert hidden.fragments(max_gap=15, frame_size=(640, 480)) == {2: 1}


def test_someone_lost_at_the_side_and_found_again_where_they_were_stayed_in_view():
    """A man in red at the image's right side, cut by it, missed for 10 frames and found again
    0.3 m from where he was: he did not walk out (return_gap). Not so without it, for a dark top
    (histograms tell those apart poorly), or without a height at both ends."""
    red, black = _look(RED), _look(BLACK)
    for look, ends, joined in ((red, {1: (1.7, 1.7), 2: (1.71, 1.71)}, {2: 1}), (black, {1: (1.7, 1.7), 2: (1.71, 1.71)}, {}),
                               (red, {1: (1.7, 1.7)}, {})):
        t = Tracker(min_hits=2, max_gap=3)
        _run_looks(t, [[(*_person(2.9, 5), look)] for _ in range(20)] + [[] for _ in range(10)]
                   + [[(*_person(2.6 - 0.02 * f, 5), look)] for f in range(20)])
        assert [tr.id for tr in t.finish()] == [1, 2]
        assert t.ended[0].box[2] >= 640 * (1 - EXIT_MARGIN)  # lost at the side
        assert t.fragments(max_gap=15, frame_size=(640, 480), end_heights=ends) == {}
        assert t.fragments(max_gap=15, frame_size=(640, 480), end_heights=ends, return_gap=20) == joined
    far = Tracker(min_hits=2, max_gap=3)  # found again 1.5 m away: may have walked out and back
    _run_looks(far, [[(*_person(2.9, 5), red)] for _ in range(20)] + [[] for _ in range(10)]
               + [[(*_person(1.4 - 0.02 * f, 5), red)] for f in range(20)])
    far.finish()
    assert far.fragments(max_gap=15, frame_size=(640, 480), end_heights={1: (1.7, 1.7), 2: (1.7, 1.7)}, return_gap=20) == {}


def test_someone_walking_into_view_later_does_not_continue_a_track_lost_inside_it():
    """A walker lost in the middle of the view, and 10 frames later someone coming in at the right
    side within reach: a new person (the mirror of walking out); picked up mid-view, joined."""
    def lost_then(second):
        t = Tracker(min_hits=2, max_gap=3)
        _run(t, [[_person(1.0 + 0.05 * f, 5)] for f in range(20)] + [[] for _ in range(10)] + second)
        t.finish()
        return t
    at_side = lost_then([[_person(2.9 - 0.05 * f, 5)] for f in range(20)])  # first box at the right side
    assert at_side.ended[1].start_box[2] >= 640 * (1 - EXIT_MARGIN)
    assert at_side.fragments(max_gap=15) == {2: 1}  # without the image's size: one person
    assert at_side.fragments(max_gap=15, frame_size=(640, 480)) == {}
    inside = lost_then([[_person(2.0 - 0.05 * f, 5)] for f in range(20)])
    assert inside.fragments(max_gap=15, frame_size=(640, 480)) == {2: 1}


def test_boxes_at_the_image_sides():
    size = (640, 480)
    assert at_image_side([0, 100, 40, 200], size) and at_image_side([600, 100, 639, 200], size)
    assert at_image_side([300, 380, 340, 479], size)  # bottom
    assert at_image_side([300, 2, 340, 100], size) and not at_image_side([300, 2, 340, 100], size, top=False)
    assert not at_image_side([300, 100, 340, 200], size)


# ---------------------------------------------------------------------- appearance and fragments
def _painted(top_bgr, legs_bgr, background=(128, 128, 128), size=(60, 120)):
    """A frame with one person painted as two blocks (a top and trousers) on a plain background,
    the person's box and foreground mask."""
    w, h = size
    frame = np.zeros((200, 200, 3), np.uint8)
    frame[:] = background
    box = np.array([70, 40, 70 + w, 40 + h], float)
    mask = np.zeros((200, 200), np.uint8)
    x0, y0 = 70 + w // 4, 40
    frame[y0:y0 + h // 2, x0:x0 + w // 2] = top_bgr
    frame[y0 + h // 2:y0 + h, x0:x0 + w // 2] = legs_bgr
    mask[y0:y0 + h, x0:x0 + w // 2] = 255
    return frame, box, mask


RED, NAVY, BLACK, JEANS = (30, 30, 200), (90, 40, 30), (20, 20, 20), (140, 90, 60)


def test_descriptors_tell_clothes_apart_whatever_the_background():
    from stature.appearance import colourfulness, describe, distance

    f1, box, m1 = _painted(RED, JEANS)
    f2, _, m2 = _painted(RED, JEANS, background=(40, 160, 40))  # the same clothes on grass
    f3, _, m3 = _painted(BLACK, JEANS)
    a, a_grass, b = (describe(f, box, m)[0] for f, m in ((f1, m1), (f2, m2), (f3, m3)))
    assert distance(a, a_grass) < 0.05  # the person's own pixels only
    assert distance(a, b) > 0.45  # the tops differ entirely, the trousers not at all
    assert colourfulness(a) > 0.9 and colourfulness(b) < 0.1
    assert np.all(np.isnan(describe(f1, box, m1, usable=[False])))  # overlapping others: no descriptor


def test_a_sign_that_moved_a_pixel_in_front_of_a_person_is_not_their_look():
    """A sign on a pole sways: the foreground mask holds its edges and print, and a person
    standing behind it took its colour as their top's (vtest.avi). With the background image a
    pixel that matches the background a pixel away is not the person's."""
    from stature.appearance import describe, distance

    TEAL, WHITE = (170, 160, 40), (235, 235, 235)
    frame, box, mask = _painted(BLACK, JEANS)
    background = np.full_like(frame, 128)
    bare = describe(frame, box, mask, background=background)[0]
    # the sign (teal with white print) over the middle of the top, in the background one pixel
    # to the left of where it stands now; the mask has its outline and print as foreground
    sign = np.zeros(frame.shape[:2], bool)
    sign[60:95, 70:130] = True
    print_rows = np.zeros_like(sign)
    print_rows[68:90:4, 78:122] = True
    painted = frame.copy()
    painted[sign] = TEAL
    painted[print_rows] = WHITE
    background[np.roll(sign, -1, axis=1)] = TEAL
    background[np.roll(print_rows, -1, axis=1)] = WHITE
    mask_now = mask.copy()
    moved = sign ^ np.roll(sign, -1, axis=1) | print_rows ^ np.roll(print_rows, -1, axis=1)
    mask_now[moved | (sign & (mask > 0))] = 255
    with_sign = describe(painted, box, mask_now, background=background)[0]
    without_background = describe(painted, box, mask_now)[0]
    assert distance(without_background, bare) > 0.3  # the sign's colours taken for the top's
    assert distance(with_sign, bare) < 0.1


def _look(top, legs=JEANS):
    from stature.appearance import describe

    frame, box, mask = _painted(top, legs)
    return describe(frame, box, mask)[0]


def _run_looks(tracker, frames):
    """Like _run, each person given as (box, position, look)."""
    for f, people in enumerate(frames):
        if not people:
            tracker.update(f, np.zeros((0, 4)), np.zeros((0, 2)), 0.6)
            continue
        boxes, pos, looks = zip(*people)
        tracker.update(f, np.array(boxes), np.array(pos), 0.6, looks=np.array(looks))


def test_a_long_occlusion_is_bridged_by_looks_not_by_someone_else():
    """A walker in red lost for 6 s (longer than the gaps position alone may bridge), then two people
    appear about where they would be: the one in red continues them, the one in black does not."""
    red, black = _look(RED), _look(BLACK)
    frames = [[(*_person(-2.0 + 0.05 * f, 6), red)] for f in range(20)] + [[] for _ in range(60)]
    frames += [[(*_person(1.3 + 0.05 * f, 6), red), (*_person(1.3 + 0.05 * f, 8), black)] for f in range(20)]
    t = Tracker(min_hits=2, max_gap=3)
    _run_looks(t, frames)
    assert [tr.id for tr in t.finish()] == [1, 2, 3]
    red_later = next(tr.id for tr in t.ended if tr.first_frame == 80 and tr.start_pos[1] == 6)
    assert t.fragments(max_gap=100, max_step=0.1, blind_gap=30, dark_gap=30) == {red_later: 1}


def test_dark_clothes_and_unseen_people_are_joined_over_short_gaps_only():
    black = _look(BLACK)
    for look in (black, np.full_like(black, np.nan)):  # dark clothes; never seen apart from others
        frames = [[(*_person(-2.0 + 0.05 * f, 6), look)] for f in range(20)] + [[] for _ in range(60)]
        frames += [[(*_person(1.3 + 0.05 * f, 6), look)] for f in range(20)]
        t = Tracker(min_hits=2, max_gap=3)
        _run_looks(t, frames)
        t.finish()
        assert t.fragments(max_gap=100, max_step=0.1, blind_gap=30, dark_gap=30) == {}
        assert t.fragments(max_gap=100, max_step=0.1, blind_gap=70, dark_gap=70) == {2: 1}


def test_fragments_of_other_heights_are_not_joined():
    frames = [[_person(-1.0 + 0.05 * f, 5)] for f in range(20)] + [[] for _ in range(10)] + \
             [[_person(-1.0 + 0.05 * f, 5)] for f in range(30, 50)]
    t = Tracker(min_hits=2, max_gap=3)
    _run(t, frames)
    t.finish()
    assert t.fragments(max_gap=15, heights={1: 1.70, 2: 1.74}) == {2: 1}
    assert t.fragments(max_gap=15, heights={1: 1.70, 2: 1.85}) == {}


def test_fragments_are_compared_in_height_where_one_ends_and_the_other_starts():
    """A camera that is off reads one person taller far away than near (vtest.avi with a camera
    refitted at focal 760 px: a man read 1.69 m walking far, 1.57 m standing near): whole tracks'
    medians 0.20 m apart, but 1.79 m where the first ended and 1.81 m where the second started:
    one person. The other way round, medians alike but 0.20 m apart at the join: two people."""
    frames = [[_person(-1.0 + 0.05 * f, 5)] for f in range(20)] + [[] for _ in range(10)] + \
             [[_person(-1.0 + 0.05 * f, 5)] for f in range(30, 50)]
    t = Tracker(min_hits=2, max_gap=3)
    _run(t, frames)
    t.finish()
    medians = {1: 1.70, 2: 1.90}
    assert t.fragments(max_gap=15, heights=medians) == {}
    assert t.fragments(max_gap=15, heights=medians, end_heights={1: (1.61, 1.79), 2: (1.81, 1.99)}) == {2: 1}
    alike = {1: 1.75, 2: 1.75}
    assert t.fragments(max_gap=15, heights=alike) == {2: 1}
    assert t.fragments(max_gap=15, heights=alike, end_heights={1: (1.65, 1.85), 2: (1.65, 1.85)}) == {}


def test_a_still_person_measured_against_a_guess_is_joined_by_their_walk_from_where_they_stood():
    """A person standing still from the first frame is measured against the painted-in guess
    behind them (head and shoes left in it: short); when they set off, their walking track starts
    where they stood, as tall as they are. Their standing height keeps that track away unless it
    is known to be a guess; one that starts metres away is still kept away by it."""
    frames = [[_person(0.0, 5)] for _ in range(30)] + [[] for _ in range(6)] + \
             [[_person(0.05 * (f - 36), 5)] for f in range(36, 60)]
    t = Tracker(min_hits=2, max_gap=3)
    _run(t, frames)
    t.finish()
    heights = {1: 1.61, 2: 1.88}
    assert t.fragments(max_gap=15, heights=heights) == {}
    assert t.fragments(max_gap=15, heights=heights, guessed={1}) == {2: 1}
    far = [[_person(0.0, 5)] for _ in range(30)] + [[] for _ in range(6)] + \
          [[_person(4.5 + 0.05 * (f - 36), 5)] for f in range(36, 60)]  # beyond JOIN_GATE (4)
    t = Tracker(min_hits=2, max_gap=3)
    _run(t, far)
    t.finish()
    assert t.fragments(max_gap=15, max_step=0.2, heights={1: 1.61, 2: 1.88}, guessed={1}) == {}
    assert t.fragments(max_gap=15, max_step=0.2, heights={1: 1.87, 2: 1.88}, guessed={1}) == {2: 1}  # a walk off, as tall


def test_a_track_that_goes_on_with_someone_else_is_split():
    """Two people meet; the detector sees one of them afterwards, in the other's clothes: the track
    is split after a few frames instead of mixing the two people, back to the first frame that
    looked unlike it (rendered fresh seed 101: a track that went on with the walker it crossed
    for 5 frames kept them, and its own walker, tracked afresh, was reported twice). The rows
    recorded since then go to the new id."""
    from stature.result import FrameRow, Recorder

    red, black = _look(RED, JEANS), _look(BLACK, BLACK)
    frames = [[(*_person(-2.0 + 0.05 * f, 6), red if f < 30 else black)] for f in range(45)]
    t = Tracker(min_hits=2, max_gap=5)
    recorder = Recorder()
    for f, dets in enumerate(frames):
        boxes = np.array([d[0] for d in dets])
        keys = t.update(f, boxes, np.array([d[1] for d in dets]), 0.6, looks=np.array([d[2] for d in dets]))
        for old, new, since in t.splits:
            recorder.split(old, new, since)
        t.splits.clear()
        for k, key in enumerate(keys):
            recorder.add(int(key), t.public_id(int(key)), FrameRow(f, boxes[k], np.zeros(2), np.zeros(2),
                                                                   1.80 if f < 30 else 1.60, True, "", 0.01, 0.001))
    tracks = t.finish()
    assert [tr.id for tr in tracks] == [1, 2]
    assert tracks[0].last_frame == 29 and tracks[1].first_frame == 30
    assert abs(tracks[0].pos[0] - (-2.0 + 0.05 * 29)) < 0.05  # it ends where its person was last seen
    first, second = recorder.people[1], recorder.people[2]
    assert (first.first_frame, first.last_frame, second.first_frame, second.last_frame) == (0, 29, 30, 44)
    assert set(first.heights) == {1.80} and set(second.heights) == {1.60} and second.seen == 15


def test_a_sole_that_jumps_inside_an_unmoved_box_keeps_the_track():
    """Far away a pixel of the foot row is a lot of ground: a position a gate and a half off, with the
    box where predicted, is still the same person."""
    frames = [[_person(0.03 * f, 5)] for f in range(15)]
    box, pos = _person(0.03 * 15, 5)
    frames.append([(box, pos + np.array([0.0, 0.9]))])  # 1.5 gates of 0.6
    frames += [[_person(0.03 * f, 5)] for f in range(16, 25)]
    ids = _run(Tracker(min_hits=2, max_gap=5), frames)
    assert {row[0] for row in ids[2:]} == {1}


def test_joining_fragments_leaves_the_records_as_they_were():
    """The result can be asked for twice (live summaries): joining copies the first record."""
    from stature.result import FrameRow, PersonRecord
    from stature.people import join_fragments

    def record(first, n, height):
        rec = PersonRecord()
        for f in range(first, first + n):
            rec.add(FrameRow(f, np.zeros(4), np.zeros(2), np.zeros(2), height, True, "", 0.01, 0.001))
        return rec

    people = {1: record(0, 10, 1.70), 2: record(20, 10, 1.72)}
    for _ in range(2):
        merged, tracks = join_fragments(people, {2: 1})
        assert tracks == {1: [1, 2]} and len(merged[1].frames) == 20
    assert len(people[1].frames) == 10 and people[1].last_frame == 9




def test_someone_standing_still_keeps_their_id_while_a_walker_passes_in_front():
    """Someone stands still; a walker steps out right in front of them (from a doorway behind,
    say) and walks off. While the two overlap the detector sees one box, the walker's, marked
    crowded. The still person's track stays where they stand: it does not follow the walker away,
    and when the two come apart each has their own id."""
    def run(crowded_known):
        t = Tracker(min_hits=3, max_gap=25)
        ids = []
        for f in range(90):
            still = _person(0.0, 6.0)
            walker = _person(0.2 - 0.06 * (f - 40), 5.6)  # from frame 40, walking left
            apart = f >= 40 and walker[1][0] < -0.5
            dets = [still] if f < 40 else [walker, still] if apart else [walker]
            crowded = np.array([40 <= f and not apart] * len(dets))
            boxes, pos = zip(*dets)
            keys = t.update(f, np.array(boxes), np.array(pos), 0.6, crowded=crowded if crowded_known else None)
            ids.append({("still" if p is still else "walker"): t.public_id(k) for p, k in zip(dets, keys)})
        return ids

    ids = run(crowded_known=True)
    before, after = ids[35]["still"], ids[-1]
    assert after["still"] == before  # the one who stood still, where they stand
    assert after["walker"] not in (before, UNMATCHED)
    # without the crowd known, the still person's track goes off with the walker (the fault)
    assert run(crowded_known=False)[-1]["walker"] == before


def test_people_side_by_side_keep_their_sides_where_their_positions_swap():
    """Two people walking side by side, located from the two halves of one merged silhouette
    (a group): where their ground positions come out crossed for a few frames (a leg of one
    counted as the other's), each track stays with its side of the image."""
    def frames(cross):
        for f in range(40):
            a, b = _person(-0.3 + 0.03 * f, 5.0), _person(0.3 + 0.03 * f, 5.0)
            if 25 <= f < 28 and cross:
                a, b = (a[0], b[1]), (b[0], a[1])  # the positions swap, the boxes keep their sides
            yield f, [a, b]

    def left_ids(groups):
        t = Tracker(min_hits=3, max_gap=20)
        left = []
        for f, people in frames(cross=True):
            boxes, pos = zip(*people)
            keys = t.update(f, np.array(boxes), np.array(pos), 0.6, groups=groups)
            left.append(t.public_id(keys[0]))
        return left

    kept = left_ids([1, 1])
    assert set(kept[3:]) == {kept[3]}  # one id for the left person throughout
    crossed = left_ids(None)
    assert crossed[26] != crossed[3]  # without the group the left box goes to the other track


def test_a_crowded_box_does_not_change_the_colour_a_track_remembers():
    """A box that touches two tracks holds several people: its torso colour is theirs mixed, so it
    does not go into the track's remembered colour (vtest.avi: a pair's track took a man's box
    mixed with theirs, then lost the pair's next box to his track on colour). A box seen apart does."""
    red, blue = np.array([200.0, 30, 30]), np.array([200.0, 30, 70])  # 40 apart: still the same track
    for crowded, expect in ((True, red), (False, None)):
        tracker = Tracker()
        for f in range(6):
            box, pos = _person(0.05 * f, 6.0)
            tracker.update(f, box[None], pos[None], 0.6, features=red[None], crowded=np.array([False]))
        for f in range(6, 12):
            box, pos = _person(0.05 * f, 6.0)
            tracker.update(f, box[None], pos[None], 0.6, features=blue[None], crowded=np.array([crowded]))
        (track,) = tracker.tracks
        if expect is not None:
            assert np.allclose(track.feature, expect)
        else:
            assert np.linalg.norm(track.feature - red) > 10  # seen apart: it moves towards the new colour


def _ended(key, first, last, start, end, vel=(0.0, 0.0)):
    """A confirmed track that ran from ground point ``start`` (frame ``first``) to ``end``."""
    return Track(key=key, box=_person(*end)[0], pos=np.array(end, float), first_frame=first, last_frame=last,
                 vel=np.array(vel, float), id=key, gate=0.6, start_pos=np.array(start, float),
                 start_box=_person(*start)[0])


def test_one_close_join_beats_two_far_ones():
    """A walker lost for 2 frames and picked up where they were heading is one person, although
    joining their two fragments to two other people's instead (each a long gap and metres away,
    within the limits) would join more fragments. (At 3 m, with JOIN_GATE 4 m, the one found late
    stands 1.1 m from where the walker would be: as likely them, and no longer a test of this.)"""
    for off in (4.0, 5.0, 6.0):
        t = Tracker(min_hits=2, max_gap=25)
        t.ended = [_ended(1, 0, 20, (-3, 5), (-2, 5), (0.05, 0)),  # the walker, lost at frame 20
                   _ended(2, 22, 50, (-1.9, 5), (-0.5, 5), (0.05, 0)),  # ... picked up at frame 22
                   _ended(3, 0, 2, (-1.9, 5 + off), (-1.9, 5 + off)),  # someone lost early, off their path
                   _ended(4, 38, 60, (-3 + off, 5), (-3 + off, 5))]  # someone found late, ahead of them
        assert t.fragments(max_gap=25) == {2: 1}


def test_a_box_cut_short_by_someone_in_front_does_not_move_the_track():
    """A walker passing behind someone: the detector's box on him jumps from his feet to his knees
    (rendered: 502 -> 434 px in one frame, its height within the size test), and the position from
    its bottom lies metres further away. The track keeps to its prediction and holds him when he
    comes out."""
    t = Tracker(min_hits=3, max_gap=20)
    ids, depth = [], []
    for f in range(60):
        box, pos = _person(-2.0 + 0.05 * f, 7.0)
        crowded = 20 <= f < 32
        if crowded:  # the lower 22 % hidden, its bottom 1.5 m further (crowded gates are wider)
            box = box - np.array([0.0, 0.0, 0.0, 0.22 * (box[3] - box[1])])
            pos = pos + np.array([0.0, 1.5])
        keys = t.update(f, box[None], pos[None], 0.9 if crowded else 0.6, crowded=[crowded])
        ids.append(t.public_id(keys[0]))
        depth.append(t.tracks[0].pos[1])
    assert set(ids[2:]) == {1}
    assert max(abs(y - 7.0) for y in depth) < 0.1


def test_a_track_whose_prediction_lags_its_person_catches_up():
    """vtest.avi's bald man turning back past a couple (focal-1196 camera): his track went on
    with someone beside him for a few frames, so when his own box came back it lay a jump (over
    half a gate) behind the track's prediction. The track was matched to his boxes but not moved,
    fell further behind each frame and lost him to a new id. Lone detections a jump away
    JUMP_FRAMES frames in a row, each a plausible step from the last, move it back onto him: one
    id throughout."""
    t = Tracker(min_hits=3, max_gap=20)
    ids = []
    for f in range(50):
        x = -1.0 + 0.05 * min(f, 20) - 0.05 * max(0, f - 20)  # walks right, turns back at frame 20
        box, pos = _person(x, 6.0)
        if 20 <= f < 25:  # hidden; the box is someone beside him walking on ahead
            box, pos = _person(x + 0.2 * (f - 19), 6.0)
        keys = t.update(f, box[None], pos[None], 2.0)  # (far off: wide gates)
        ids.append(t.public_id(keys[0]))
    assert set(ids[2:]) == {1}
    assert abs(t.tracks[0].pos[0] - x) < 0.1  # on him, not where it predicted



def test_a_track_whose_box_was_bent_small_follows_its_person_again():
    """The same man's track kept a box 57 px tall taken in the crowd while his own boxes were 80:
    none was 'as tall' as it, so none moved it (matched, coasting, until he left its gate). Lone
    boxes taller than the track's, as tall as each other, JUMP_FRAMES frames in a row, move it."""
    t = Tracker(min_hits=3, max_gap=20)
    ids = []
    for f in range(60):
        box, pos = _person(-1.0 + 0.05 * f, 6.0)
        if 20 <= f < 24:  # in a crowd: boxes shrinking a little each frame (his head hidden)
            box = box.copy()
            box[1] = box[3] - (0.85 ** (f - 19)) * (box[3] - box[1])
        keys = t.update(f, box[None], pos[None], 0.6)
        ids.append(t.public_id(keys[0]))
    assert set(ids[2:]) == {1}
    assert abs(t.tracks[0].box[1] - box[1]) < 2.0  # its box is his again
