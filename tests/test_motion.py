"""Background subtraction on synthetic arrays: masks, shadows, seeding, protected learning."""

import numpy as np
import pytest

from stature.motion import (BACKGROUND, FOREGROUND, SHADOW, MOTION_NAMES, bootstrap_background, edge_contrast,
                            enlarge_boxes, is_ghost, make_motion, shadow_like)


def _scene(seed=0, noise=1.5):
    rng = np.random.default_rng(seed)
    bg = np.zeros((60, 80, 3), np.uint8)
    bg[:, :40] = (60, 110, 170)
    bg[:, 40:] = (140, 140, 140)

    def frame(person_at=None, shadow=False):
        f = bg.astype(float) + rng.normal(0, noise, bg.shape)
        if person_at is not None:
            x, y = person_at
            f[y:y + 20, x:x + 8] = (30, 40, 200)
        if shadow:
            f[50:56, 45:75] = bg[50:56, 45:75] * 0.6
        return np.clip(f, 0, 255).astype(np.uint8)

    return bg, frame


@pytest.mark.parametrize("scale", [1.0, 0.5])
@pytest.mark.parametrize("name", ["mog2", "knn", "running-average"])
def test_seeded_model_finds_person_and_labels_shadow(name, scale):
    """Also run on frames shrunk to half (ScaledMotion): the mask and the background come back
    at full size."""
    bg, frame = _scene()
    m = make_motion(name, scale=scale)
    m.seed(bg)
    for _ in range(5):
        m.learn(frame())
    mask = m.apply(frame(person_at=(50, 10), shadow=True))
    person = mask[10:30, 50:58]
    assert (person == FOREGROUND).mean() > 0.95
    assert (mask[50:56, 60:75] == SHADOW).mean() > 0.8  # plain darkening = shadow, not person
    outside = np.ones(mask.shape, bool)
    outside[10:30, 50:58] = False
    outside[50:56, 45:75] = False
    assert (mask[outside] == BACKGROUND).mean() > 0.99
    assert mask.shape == bg.shape[:2] and m.background().shape == bg.shape
    assert np.abs(m.background().astype(int) - bg).max() <= 8


@pytest.mark.parametrize("scale", [1.0, 0.5])
@pytest.mark.parametrize("name", ["mog2", "knn", "running-average"])
def test_apply_does_not_learn_and_protected_person_is_not_absorbed(name, scale):
    bg, frame = _scene(1)
    m = make_motion(name, learning_rate=0.05, scale=scale)
    m.seed(bg)
    box = np.array([[48, 8, 60, 32]])
    for _ in range(60):  # a person standing still, protected by the tracker's box
        f = frame(person_at=(50, 10))
        m.apply(f)
        m.learn(f, protect=box)
    assert (m.apply(frame(person_at=(50, 10)))[10:30, 50:58] == FOREGROUND).mean() > 0.95
    assert np.abs(m.background()[10:30, 50:58].astype(int) - bg[10:30, 50:58]).max() <= 8
    for _ in range(60):  # unprotected: absorbed with this fast rate
        m.learn(frame(person_at=(50, 10)))
    assert (m.apply(frame(person_at=(50, 10)))[10:30, 50:58] == FOREGROUND).mean() < 0.2
    assert np.abs(m.background()[10:30, 50:58].astype(int) - (30, 40, 200)).max() < 40


def test_unseeded_model_takes_first_frame_as_background():
    bg, frame = _scene(2)
    m = make_motion("mog2")
    first = frame(person_at=(10, 10))
    assert (m.apply(first) == FOREGROUND).mean() < 0.01
    later = m.apply(frame())
    assert (later[10:30, 10:18] == FOREGROUND).mean() > 0.9  # the ghost the paper's approach leaves


def test_a_ghost_is_told_from_a_person_by_whose_outline_the_foreground_has():
    """A person the model learnt who then left (a ghost: foreground in their shape, but the frame
    there is plain ground) against the same person in front of the learnt empty ground, on a
    textured ground whose own edges are everywhere."""
    import cv2

    rng = np.random.default_rng(7)
    ground = cv2.GaussianBlur(rng.normal(128, 40, (80, 60, 3)), (0, 0), 0.8).clip(0, 255).astype(np.uint8)
    person = ground.copy()
    person[15:65, 24:36] = (40, 50, 170)  # a 50 px tall figure
    person[8:16, 27:33] = (60, 90, 120)  # a head
    box = (22, 6, 38, 67)
    for scene, frame, ghost in ((person, ground, True), (ground, person, False)):
        m = make_motion("mog2")
        m.seed(scene)
        noisy = np.clip(frame.astype(float) + rng.normal(0, 1.5, frame.shape), 0, 255).astype(np.uint8)
        mask = m.apply(noisy)
        assert (mask[20:60, 26:34] == FOREGROUND).mean() > 0.9  # foreground either way
        contrast = edge_contrast(noisy, m.background(), mask, box)
        assert (contrast < 0.5) if ghost else (contrast > 1.0), contrast
        assert is_ghost(noisy, m.background(), mask, box) is ghost
    flat = np.full_like(ground, 128)  # no edge in the background: nothing to judge by
    m = make_motion("mog2")
    m.seed(flat)
    frame = flat.copy()
    frame[15:65, 24:36] = (40, 50, 170)
    assert edge_contrast(frame, m.background(), m.apply(frame), box) is None and not is_ghost(frame, m.background(), m.apply(frame), box)


def test_temporal_difference_and_none():
    bg, frame = _scene(3)
    d = make_motion("diff")
    d.apply(frame(person_at=(10, 10)))
    mask = d.apply(frame(person_at=(14, 10)))
    assert mask[10:30, 10:14].mean() > 200 and mask[10:30, 18:22].mean() > 200
    assert mask[10:30, 14:18].mean() < 50  # overlap of the two positions: a hole
    n = make_motion("none")
    assert n.apply(frame()) is None and not n.has_mask
    assert set(MOTION_NAMES) == {"mog2", "knn", "diff", "running-average", "none"}
    with pytest.raises(ValueError):
        make_motion("optical-flow")


def test_shadow_like_separates_darkening_from_colour():
    bg = np.full((4, 4, 3), 150, np.uint8)
    f = bg.copy()
    f[0] = 90  # shadow: 60 %
    f[1] = (150, 60, 60)  # a coloured object
    f[2] = 20  # a very dark object (dark shoes)
    s = shadow_like(f, bg)
    assert s[0].all() and not s[1].any() and not s[2].any() and not s[3].any()


def test_bootstrap_median_removes_people_even_when_lingering():
    bg, frame = _scene(4, noise=0.5)
    frames, boxes = [], []
    for i in range(9):
        x = 10 if i < 6 else 30 + 5 * i  # lingers at x=10 for two thirds of the samples
        frames.append(frame(person_at=(x, 10)))
        boxes.append(np.array([[x, 10, x + 8, 30]]))
    plain = bootstrap_background(frames)
    assert np.abs(plain[10:30, 10:18].astype(int) - bg[10:30, 10:18]).max() > 50  # median fails
    masked = bootstrap_background(frames, boxes)
    assert np.abs(masked.astype(int) - bg).max() <= 3


def test_enlarge_boxes():
    np.testing.assert_allclose(enlarge_boxes(np.array([[10, 20, 30, 60]]), 0.1), [[8, 16, 32, 64]])


def test_normalise_undoes_a_global_light_change():
    bg, frame = _scene(5)
    m = make_motion("mog2")
    m.seed(bg)
    dim = np.clip(frame(person_at=(50, 10)).astype(float) * 0.6, 0, 255).astype(np.uint8)
    assert (m.apply(dim) != BACKGROUND).mean() > 0.5  # the whole scene looks changed
    mask = m.apply(m.normalise(dim))
    assert (mask[10:30, 50:58] == FOREGROUND).mean() > 0.95
    outside = np.ones(mask.shape, bool)
    outside[10:30, 50:58] = False
    assert (mask[outside] == BACKGROUND).mean() > 0.98
    assert make_motion("none").normalise(dim) is dim


def test_a_person_who_never_moves_is_painted_out_head_and_all():
    """A person standing still through every sample, with hair of the wall's colour and the head's
    top above the detector's box (as SSDLite boxes a grey head): the empty scene is still
    recovered where the head was."""
    rng = np.random.default_rng(5)
    h, w = 240, 200
    bg = np.zeros((h, w, 3), np.float64)
    bg[:120] = (170, 185, 200)  # a light wall ...
    bg[120:] = (60, 120, 70)  # ... over grass
    bg += rng.normal(0, 4, bg.shape)  # texture of its own
    person = bg.copy()
    yy, xx = np.mgrid[0:h, 0:w]
    head = (xx - 100) ** 2 + (yy - 52) ** 2 <= 11 ** 2
    person[head] = (120, 150, 205)  # a face ...
    person[head & (yy < 50)] = (165, 181, 197)  # ... under hair of the wall's colour
    person[62:140, 82:118] = (40, 150, 200)  # shirt
    person[140:215, 86:98] = person[140:215, 102:114] = (90, 50, 30)  # legs
    frames = [np.clip(person + rng.normal(0, 1.5, bg.shape), 0, 255).astype(np.uint8) for _ in range(9)]
    boxes = [np.array([[78.0, 53, 122, 216]])] * 9  # box top 12 px below the head top (41)
    out = bootstrap_background(frames, boxes).astype(float)
    err = np.abs(out - bg).max(axis=2)
    assert np.median(err[head]) < 12  # the wall again, not the face
    assert np.median(err[62:140, 82:118]) < 25  # nor the shirt


def test_a_still_person_missed_in_some_samples_is_left_out_of_all():
    """The detector finds a person who never moves in only some of the background's samples:
    their box is left out of every sample (else the median keeps them); a walker's boxes stay
    where they were found."""
    from stature.bootstrap import still_boxes_everywhere

    bg, frame = _scene(6, noise=1.0)
    frames, boxes = [], []
    for i in range(8):
        f = frame(person_at=(10, 10))  # still, found in samples 0, 3 and 6 only
        x = 40 + 3 * i
        f[30:50, x:x + 8] = (200, 200, 60)  # a walker, found in every sample
        frames.append(f)
        boxes.append(np.array([[8.0, 8, 20, 32], [x - 1, 29, x + 9, 51]])[[0, 1] if i % 3 == 0 else [1]])
    out = still_boxes_everywhere(frames, boxes)
    assert all(len(b) == 2 for b in out)  # the still box added where it was missed, once
    assert all(np.allclose(b[-1 if i % 3 else 0], [8, 8, 20, 32]) for i, b in enumerate(out))
    assert np.abs(bootstrap_background(frames, boxes)[10:30, 10:18].astype(int) - bg[10:30, 10:18]).max() > 50
    clean = bootstrap_background(frames, out)[10:30, 10:18].astype(int)
    assert np.median(np.abs(clean - bg[10:30, 10:18])) < 10


def test_a_still_person_in_a_noisy_video_is_left_out_of_all_samples_too():
    """Sensor noise of sigma 9 over everything (the person too): a still person's box changes by
    ~7 grey levels from sample to sample, over the fixed 6 that tells a still person. The limit
    grows with the samples' noise (bootstrap.sample_noise), so they are still left out of every
    sample; a walker's box, which shows them in one sample only, is still not taken for a still
    person."""
    from stature.bootstrap import STILL_MAX_CHANGE, sample_noise, still_boxes_everywhere

    rng = np.random.default_rng(4)
    bg = np.zeros((60, 80, 3), np.uint8)
    bg[:, :40] = (60, 110, 170)
    bg[:, 40:] = (140, 140, 140)
    frames, boxes = [], []
    for i in range(8):
        f = bg.astype(float)
        f[10:30, 10:18] = (30, 40, 200)  # still, found in samples 0, 3 and 6 only
        x = 44 + 3 * i
        f[30:50, x:x + 8] = (200, 200, 60)  # a walker, found in every sample
        frames.append(np.clip(f + rng.normal(0, 9.0, f.shape), 0, 255).astype(np.uint8))
        boxes.append(np.array([[8.0, 8, 20, 32], [x - 1, 29, x + 9, 51]])[[0, 1] if i % 3 == 0 else [1]])
    assert 7.5 < sample_noise(frames) < 10.5
    fixed = still_boxes_everywhere(frames, boxes, max_change=STILL_MAX_CHANGE)
    assert [len(b) for b in fixed] == [len(b) for b in boxes]  # the fixed limit: not found still
    out = still_boxes_everywhere(frames, boxes)
    assert all(len(b) == 2 for b in out)  # the still box in every sample, the walker's own only
    assert all(np.allclose(b[-1 if i % 3 else 0], [8, 8, 20, 32]) for i, b in enumerate(out))
    assert all(sum(np.allclose(x, [43 + 3 * i, 29, 53 + 3 * i, 51]) for x in b) == 1 for i, b in enumerate(out))


def test_a_still_person_passed_in_front_of_in_one_sample_is_still_left_out_of_all():
    """Someone passing in front of a still person in one sample (here one the detector missed them
    in) changes their box's pixels there: they are still a person who never moves, left out of
    every sample. The passer-by's own box, whose pixels are theirs only in that sample, is not."""
    from stature.bootstrap import still_boxes_everywhere

    bg, frame = _scene(6, noise=1.0)
    frames, boxes = [], []
    for i in range(8):
        f = frame(person_at=(10, 10))  # still, found in samples 0, 3 and 6 only
        b = [np.array([8.0, 8, 20, 32])] if i % 3 == 0 else []
        if i == 4:
            f[12:36, 6:22] = (200, 200, 60)  # someone passing in front, found
            b.append(np.array([5.0, 11, 23, 37]))
        frames.append(f)
        boxes.append(np.array(b).reshape(-1, 4))
    out = still_boxes_everywhere(frames, boxes)
    for i, b in enumerate(out):
        assert any(np.allclose(x, [8, 8, 20, 32]) for x in b)  # the still person's box in every sample
        assert i == 4 or not any(np.allclose(x, [5, 11, 23, 37]) for x in b)  # the passer-by's only in theirs
    assert np.abs(bootstrap_background(frames, boxes)[10:30, 10:18].astype(int) - bg[10:30, 10:18]).max() > 50
    clean = bootstrap_background(frames, out)[10:30, 10:18].astype(int)
    assert np.median(np.abs(clean - bg[10:30, 10:18])) < 10


def test_a_still_persons_box_cut_short_by_a_passer_by_does_not_let_them_into_the_ground_below():
    """In one sample someone passes in front of a still person's legs, and the detector's box on
    the still person stops at the shins: the ground under their feet, left out of the other samples
    (their boxes grown by the pad), would be seen in that one sample only and take the passer-by's
    colour (fresh seed 79-2: +10.3 cm). The box is grown to the still person's: that ground is a
    guess from all the samples, which mostly show it empty."""
    from stature.motion import background_and_unseen
    from stature.bootstrap import still_boxes_everywhere

    bg, frame = _scene(9, noise=1.0)
    frames, boxes = [], []
    for i in range(8):
        f = frame(person_at=(10, 10))  # rows 10-29, columns 10-17
        b = np.array([[8.0, 8, 20, 32]])
        if i == 4:
            f[20:45, 6:22] = (200, 200, 60)  # passing in front, not found
            b = np.array([[8.0, 8, 20, 22]])
        frames.append(f)
        boxes.append(b)
    ground = (slice(31, 35), slice(10, 18))  # under the feet, inside the other samples' grown boxes
    before, _ = background_and_unseen(frames, boxes)
    assert np.abs(before[ground].astype(int) - bg[ground]).max() > 50  # the passer-by, seen there once
    out = still_boxes_everywhere(frames, boxes)
    assert np.allclose(out[4], [[8, 8, 20, 32]])
    background, unseen = background_and_unseen(frames, out)
    assert np.abs(background[ground].astype(int) - bg[ground]).max() < 10
    assert unseen[ground].all()  # never seen apart from the person: a guess


def test_a_person_who_stood_and_left_during_the_samples_leaves_the_place_seen_empty():
    """A person standing in 7 of 8 samples (found in three) and gone in the last: their box goes to
    the samples that show them, not to the one that shows the place empty, which is then seen."""
    from stature.motion import background_and_unseen
    from stature.bootstrap import still_boxes_everywhere

    bg, frame = _scene(8, noise=1.0)
    frames = [frame(person_at=(10, 10) if i < 7 else None) for i in range(8)]
    boxes = [np.array([[8.0, 8, 20, 32]]) if i % 3 == 0 else np.zeros((0, 4)) for i in range(8)]
    out = still_boxes_everywhere(frames, boxes)
    assert [len(b) for b in out] == [1] * 7 + [0]
    background, unseen = background_and_unseen(frames, out)
    assert not unseen[10:30, 10:18].any()
    assert np.median(np.abs(background[10:30, 10:18].astype(int) - bg[10:30, 10:18])) < 10


def test_a_still_person_who_sways_in_the_last_sample_is_not_taken_for_the_place_seen_empty():
    """A person standing through all 8 samples (found in three) sways a pixel in the last one: that
    sample differs a little more from the others than a still box may (``max_change``), but far
    less than the place seen empty would. It still gets their box: given none, it is the one sample
    that sees their place, and the median would keep them in the background (the CCTV stand-in's
    still woman in view from frame 0: never measured nor tracked until she walked)."""
    from stature.motion import background_and_unseen
    from stature.bootstrap import EMPTY_CHANGE, still_boxes_everywhere

    bg, frame = _scene(8, noise=1.0)
    frames = [frame(person_at=(10, 10)) for _ in range(8)]
    swayed = frames[-1].astype(float)  # the right side a pixel further right, the left blurred
    swayed[10:30, 17], swayed[10:30, 18], swayed[10:30, 16] = bg[10:30, 17], (30, 40, 200), (45, 75, 185)
    frames[-1] = swayed.astype(np.uint8)
    boxes = [np.array([[8.0, 8, 20, 32]]) if i % 3 == 0 else np.zeros((0, 4)) for i in range(8)]
    crops = np.stack([f[8:32:2, 8:20:2] for f in frames]).astype(np.float32)
    change = np.abs(crops - np.median(crops, axis=0)).mean(axis=(1, 2, 3))[-1]
    assert 6.0 < change < EMPTY_CHANGE * 6.0  # swayed: over max_change, well under the place empty
    out = still_boxes_everywhere(frames, boxes)
    assert [len(b) for b in out] == [1] * 8
    background, unseen = background_and_unseen(frames, out)
    assert unseen[12:28, 12:18].all()  # never seen empty: a guess, not the person
    assert np.median(np.abs(background[12:28, 12:18].astype(int) - bg[12:28, 12:18])) < 10


def test_the_background_behind_a_person_who_never_moves_is_known_to_be_a_guess():
    from stature.motion import background_and_unseen

    bg, frame = _scene(7, noise=1.0)
    frames = [frame(person_at=(10, 10)) for _ in range(6)]
    for k, f in enumerate(frames):  # and one who walks through
        f[30:50, 40 + 4 * k:48 + 4 * k] = (200, 200, 60)
    boxes = [np.array([[8.0, 8, 20, 32], [39 + 4 * k, 29, 49 + 4 * k, 51]]) for k in range(6)]
    _, unseen = background_and_unseen(frames, boxes)
    assert unseen[12:28, 12:18].all()  # behind the one standing still
    assert not unseen[30:50, 40:70].any() and not unseen[:, 60:].any()  # seen empty between the walker's steps


def _still_person_with_shoes(seed=8):
    rng = np.random.default_rng(seed)
    h, w = 260, 200
    bg = np.zeros((h, w, 3), np.float64)
    bg[:100] = (170, 185, 200)  # a wall ...
    bg[100:] = (110, 110, 115)  # ... over grey asphalt
    bg += rng.normal(0, 4, bg.shape)
    person = bg.copy()
    yy, xx = np.mgrid[0:h, 0:w]
    person[(xx - 100) ** 2 + (yy - 42) ** 2 <= 11 ** 2] = (120, 150, 205)  # head
    person[52:130, 82:118] = (235, 235, 235)  # white shirt
    person[130:225, 86:98] = person[130:225, 102:114] = (140, 160, 190)  # khaki trousers
    person[225:234, 84:99] = person[225:234, 101:116] = (20, 20, 20)  # black shoes
    frames = [np.clip(person + rng.normal(0, 1.5, bg.shape), 0, 255).astype(np.uint8) for _ in range(9)]
    return bg, frames


def test_the_legs_below_a_still_persons_short_box_are_painted_out_too():
    """A person who never moves, whose detector box stops at the knees (SSDLite's boxes do): the
    median keeps the legs and shoes below the box, and the sole was read at the box's bottom (a
    1.64 m person read 1.74 m). The legs, the shoes under them included, are painted out and known
    to be a guess; with a box down to the soles nothing below it is touched."""
    from stature.motion import background_and_unseen

    bg, frames = _still_person_with_shoes()
    short = [np.array([[78.0, 30, 122, 170]])] * 9  # stops 64 px above the soles (234)
    out, unseen = background_and_unseen(frames, short)
    err = np.abs(out.astype(float) - bg).max(axis=2)
    assert np.median(err[175:225, 86:98]) < 20 and np.median(err[175:225, 102:114]) < 20  # the legs: asphalt again
    assert np.median(err[225:234, 84:116]) < 20  # and the shoes
    assert unseen[180:234, 88:112].all()
    from stature.motion import legs_below_box

    median = np.median(np.stack(frames), axis=0).round().astype(np.uint8)
    body = np.abs(median.astype(float) - bg).max(axis=2) > 30  # the person's pixels
    assert legs_below_box(median, body, np.array([78.0, 30, 122, 236])) is None  # a box down to the soles
    found = legs_below_box(median, body & (np.arange(260)[:, None] < 170), np.array([78.0, 30, 122, 170]))
    (x, y), hole = found
    rows = np.flatnonzero(hole.any(axis=1)) + y
    assert 225 <= rows.max() <= 240  # down to the shoes' soles, not into the asphalt


def test_legs_the_first_cut_left_inside_a_still_persons_box_are_painted_out_too(monkeypatch):
    """GrabCut in the box can keep only the upper body (khaki legs on brown pavers, CCTV stand-in:
    the legs stayed in the background, the man's pixels ended at the hips and his torso, 1.0 m
    tall, fell out of the plausible and was learnt away). A first cut that stops more than
    LEGS_SHORT of the box's height above the box's bottom is taken for a box that stops there:
    the legs are cut from its bottom down, as under a short box."""
    import cv2

    from stature.motion import background_and_unseen

    bg, frames = _still_person_with_shoes()
    box = [np.array([[78.0, 30, 122, 236]])] * 9  # down to the soles (234)
    real = cv2.grabCut
    calls = []

    def hips_only(img, mask, *args):  # the first cut loses everything under the hips (row 140)
        out = real(img, mask, *args)
        if not calls:
            y0 = int(max(0, 30 - 0.3 * 206))  # the first cut's region starts 0.3 box heights above the box
            mask[140 - y0:] = np.where(mask[140 - y0:] == cv2.GC_FGD, cv2.GC_BGD, mask[140 - y0:])
            mask[140 - y0:] = np.where(mask[140 - y0:] == cv2.GC_PR_FGD, cv2.GC_PR_BGD, mask[140 - y0:])
        calls.append(1)
        return out

    monkeypatch.setattr(cv2, "grabCut", hips_only)
    out, unseen = background_and_unseen(frames, box)
    err = np.abs(out.astype(float) - bg).max(axis=2)
    assert len(calls) == 2  # the first cut, then the legs' cut
    assert np.median(err[150:225, 86:98]) < 20 and np.median(err[150:225, 102:114]) < 20  # the legs: asphalt again
    assert unseen[150:225, 88:112].all()


def test_the_knees_where_the_two_cuts_meet_are_painted_out_too():
    """The first cut (GrabCut in the box) can leave out the knees just above the box's bottom; the
    legs' cut painted from the box's bottom down, so a band of leg stayed in the background there,
    cutting the person's pixels in two at the knee (fresh seed 13: a still 1.64 m person's soles
    were lost after 50 frames, +3.2 cm). The legs' hole starts a tenth of the box's height above
    its bottom."""
    from stature.motion import legs_below_box

    bg, frames = _still_person_with_shoes()
    median = np.median(np.stack(frames), axis=0).round().astype(np.uint8)
    body = np.abs(median.astype(float) - bg).max(axis=2) > 30
    first_cut = body & (np.arange(260)[:, None] < 160)  # stopped 10 px above the box's bottom (170)
    (x, y), hole = legs_below_box(median, first_cut, np.array([78.0, 30, 122, 170]))
    full = np.zeros(body.shape, bool)
    full[y:y + hole.shape[0], x:x + hole.shape[1]] = hole
    knees = body[160:170] & ~first_cut[160:170]
    assert knees.any() and full[160:170][knees].all()


def test_samples_taken_in_fading_light_are_brought_to_one_light():
    """The background's samples taken while the light fades to half: their spread from the median
    was the light's, and MOG2 seeded with it missed a walker. Brought to one light, the spread is
    the noise again, and a frame at full light is left as it is."""
    from stature.motion import noise_variance, same_light

    rng = np.random.default_rng(9)
    bg, _ = _scene(9)
    frames = [np.clip(bg * light + rng.normal(0, 1.5, bg.shape), 0, 255).astype(np.uint8)
              for light in np.linspace(1.0, 0.5, 7)]
    raw = noise_variance(frames, np.median(np.stack(frames), axis=0))
    even = same_light(frames)
    assert np.array_equal(even[3], frames[3])  # the reference: the middle sample
    assert noise_variance(even, np.median(np.stack(even), axis=0)) < 0.05 * raw
    assert np.abs(even[0].astype(int) - even[-1].astype(int)).mean() < 2.5


def _sway_outline(shape, cx=100.0, cy=44.0, r=12.0, value=20.0):
    """What a swaying still person's head and shoulders leave in the samples' median deviation:
    their outline (a ring for the head, lines down from the shoulders), nothing inside."""
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    sway = np.zeros(shape, np.float32)
    sway[np.abs(np.hypot(xx - cx, yy - cy) - r) < 0.75] = value
    sway[62:140, int(cx) - 19] = sway[62:140, int(cx) + 19] = value
    sway[56:62, int(cx) - 5] = sway[56:62, int(cx) + 5] = value
    return sway


def test_the_top_of_a_still_head_that_grabcut_left_out_comes_back_from_its_sway():
    """Grey hair against a wall of its colours: GrabCut cuts the face, chest and legs of a person
    who never moves, and leaves the hair to the scene (rendered still people then read -7 to -18
    cm). The outline their sway draws over the samples puts the top of the head back, to the
    outline's top; a picture without sway changes nothing."""
    from stature.motion import _head_by_sway

    shape = (260, 200)
    never_seen = np.zeros(shape, bool)
    never_seen[20:240, 70:130] = True
    cut = np.zeros(shape, np.uint8)
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    cut[(np.hypot(xx - 100, yy - 44) <= 11.5) & (yy >= 44)] = 1  # the face, from 44 down
    cut[56:62, 96:105] = cut[62:140, 82:119] = 1
    cut[140:234, 86:98] = cut[140:234, 102:114] = 1  # the legs, down to the soles
    box = np.array([80.0, 38, 120, 236])  # its top 6 px under the head's (32)
    out = _head_by_sway(cut, _sway_outline(shape), never_seen, box)
    rows = np.flatnonzero(out.any(axis=1))
    assert rows[0] == 32  # the outline's top
    assert out[38, 90:111].all() and not out[38, :87].any() and not out[38, 113:].any()  # within the head's sides
    assert (out[44:] == cut[44:]).all()
    assert (_head_by_sway(cut, np.zeros(shape, np.float32), never_seen, box) == cut).all()
    # a cut-out that lost the legs as well (khaki trousers on brown pavers, CCTV stand-in): with
    # its head put back the person read 1.29 m for 1.82 (the sole at the thighs), and so it is left
    # as it is (and the person is not measured from it)
    no_legs = cut.copy()
    no_legs[140:] = 0
    assert (_head_by_sway(no_legs, _sway_outline(shape), never_seen, box) == no_legs).all()


def test_a_still_cut_out_that_ran_above_the_head_is_cut_back_to_its_sway():
    """GrabCut's cut-out of a still person can run above the head into a dark window there; its
    painted fill then differed from the scene and the head top was read in the window (+11 cm).
    Above the outline that the person's sway draws, and beside the head in the head's rows, the
    cut-out is taken off; the head and the body stay."""
    from stature.motion import _head_by_sway

    shape = (260, 200)
    never_seen = np.zeros(shape, bool)
    never_seen[10:240, 60:140] = True
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    head = (np.hypot(xx - 100, yy - 44) <= 12) & (yy <= 56)
    cut = np.zeros(shape, np.uint8)
    cut[head] = 1
    cut[56:62, 96:105] = cut[62:140, 82:119] = 1
    cut[14:50, 66:96] = 1  # the window beside and above the head
    box = np.array([80.0, 38, 120, 236])
    out = _head_by_sway(cut, _sway_outline(shape), never_seen, box)
    assert np.flatnonzero(out.any(axis=1))[0] == 31  # a pixel above the outline's top (32) at most
    assert out[head & (yy >= 31)].all()  # the head kept
    assert not out[31:40, 66:84].any()  # the window beside it given back
    assert (out[60:] == cut[60:]).all()
