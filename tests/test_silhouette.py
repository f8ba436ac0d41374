"""Head top and sole from a person's pixels, to a fraction of a pixel, on anti-aliased figures."""

import numpy as np
import pytest

from _figure import Figure, render_figure
from stature.motion import make_motion
from stature.silhouette import locate_person


def _mask(fig, rng):
    m = make_motion("mog2")
    m.seed(fig.background)
    for _ in range(3):
        m.learn(np.clip(fig.background + rng.normal(0, 2, fig.background.shape), 0, 255).astype(np.uint8))
    return m.apply(fig.image), m.background()


def _errors(fig, s):
    along = -fig.up
    return float((s.head - fig.head) @ along), float((s.sole - fig.sole) @ along)


@pytest.mark.parametrize("roll", [0.0, 8.0])
@pytest.mark.parametrize("shadow", [0.0, 0.4, 0.55])
def test_head_and_sole_within_a_fraction_of_a_pixel(roll, shadow):
    rng = np.random.default_rng(int(roll * 10 + shadow * 100))
    errs = []
    for _ in range(6):
        fig = render_figure(top=(80 + rng.uniform(-1, 1), 40 + rng.uniform(-1, 1)), height=rng.uniform(90, 160),
                            roll_deg=roll, shadow=shadow, rng=rng)
        mask, bg = _mask(fig, rng)
        s = locate_person(fig.image, mask, bg, fig.box, fig.up)
        errs.append(_errors(fig, s))
        assert s.upright and not s.touches_edge and s.foreground > 0.5
    e = np.array(errs)
    dark = shadow > 0.5  # a cast shadow darker than the shoes' own anti-aliasing can tell apart
    assert np.abs(e.mean(axis=0)).max() < (0.7 if dark else 0.25)  # bias, px
    assert np.abs(e).max() < (1.0 if dark else 0.6)


def test_box_stopping_at_the_knees_still_finds_the_sole():
    rng = np.random.default_rng(1)
    fig = render_figure(height=140, rng=rng)
    mask, bg = _mask(fig, rng)
    knees = fig.box.copy()
    knees[3] = fig.box[1] + 0.72 * (fig.box[3] - fig.box[1])
    s = locate_person(fig.image, mask, bg, knees, fig.up)
    assert abs(_errors(fig, s)[1]) < 0.5


def test_grey_hair_flagged_as_shadow_is_still_the_head():
    rng = np.random.default_rng(2)
    bg = np.full((240, 160, 3), 170, np.uint8)
    fig = render_figure(height=140, background=bg, colours={"hair": (120, 120, 120)}, rng=rng)
    mask, model_bg = _mask(fig, rng)
    assert (mask[int(fig.head[1]) + 1:int(fig.head[1]) + 4, int(fig.head[0])] == 127).any()  # MOG2 calls it shadow
    s = locate_person(fig.image, mask, model_bg, fig.box, fig.up)
    assert abs(_errors(fig, s)[0]) < 0.5


def test_no_foreground_cut_by_edge_lying_and_no_mask():
    rng = np.random.default_rng(3)
    fig = render_figure(height=140, rng=rng)
    mask, bg = _mask(fig, rng)
    assert locate_person(fig.background, np.zeros_like(mask), bg, fig.box, fig.up) is None
    cut = render_figure(top=(80, -20), height=140, rng=rng)
    mask_cut, bg_cut = _mask(cut, rng)
    box = cut.box.copy()
    box[1] = 0
    assert locate_person(cut.image, mask_cut, bg_cut, box, cut.up).touches_edge
    lying = render_figure(top=(150, 60), height=120, lying=True, rng=rng)
    mask_l, bg_l = _mask(lying, rng)
    assert not locate_person(lying.image, mask_l, bg_l, lying.box, (0.0, -1.0)).upright
    raw = locate_person(fig.image, None, None, fig.box)
    np.testing.assert_allclose(raw.sole, [(fig.box[0] + fig.box[2]) / 2, fig.box[3]])


def test_lean_is_measured_along_the_body_axis():
    """A standing person's upper half with arms held out is about as wide as tall: upright all the
    same; a body leaning 30 deg is not."""
    from stature.silhouette import MAX_TILT_DEG, _tilt_deg

    standing = np.zeros((60, 120), bool)  # head to hips
    standing[0:14, 52:68] = True  # head
    standing[14:60, 40:80] = True  # torso
    standing[16:60, 4:16] = standing[16:54, 104:116] = True  # arms well out, uneven lengths
    standing[16:22, 4:40] = standing[16:22, 80:116] = True
    assert _tilt_deg(standing) < 5
    yy, xx = np.mgrid[0:120, 0:120]
    leaning = np.abs(xx - (20 + np.tan(np.radians(30)) * (119 - yy))) < 12
    assert abs(_tilt_deg(leaning) - 30) < 3 and _tilt_deg(leaning) > MAX_TILT_DEG


def test_box_stopping_at_the_chin_still_finds_the_head_top():
    """A detector box whose top is at the chin (a fifth of the person below the head top): the
    person's pixels run out of the region's top, so it looks higher."""
    rng = np.random.default_rng(4)
    fig = render_figure(top=(80.3, 40.4), height=150, rng=rng)
    mask, bg = _mask(fig, rng)
    chin = fig.box.copy()
    chin[1] = fig.box[1] + 0.2 * (fig.box[3] - fig.box[1])
    s = locate_person(fig.image, mask, bg, chin, fig.up)
    assert abs(_errors(fig, s)[0]) < 0.5 and abs(_errors(fig, s)[1]) < 0.5


def _pair(rng, gap_h=0.255):
    """Two figures side by side, their shirts touching (the second 12 px shorter): one blob."""
    first = render_figure(top=(55.3, 40.2), height=140, rng=rng, noise=0.0)
    second = render_figure(top=(55.3 + gap_h * 140, 52.6), height=128, background=first.image, rng=rng)
    m = make_motion("mog2")
    m.seed(first.background)
    for _ in range(3):
        m.learn(np.clip(first.background + rng.normal(0, 2, first.background.shape), 0, 255).astype(np.uint8))
    return first, second, m.apply(second.image), m.background()


def test_people_side_by_side_show_two_heads():
    """Two people whose pixels merged into one blob (the detector boxes them as one): two heads
    along the top, the dip between them; each alone: one head."""
    rng = np.random.default_rng(5)
    first, second, mask, bg = _pair(rng)
    union = np.r_[np.minimum(first.box[:2], second.box[:2]), np.maximum(first.box[2:], second.box[2:])]
    merged = locate_person(second.image, mask, bg, union, first.up)
    assert merged.heads == 2 and first.head[0] < merged.splits[0] < second.head[0]
    alone = locate_person(first.image, _mask(first, rng)[0], first.background, first.box, first.up)
    assert alone.heads == 1 and not alone.splits


def test_one_person_with_a_hand_up_a_pole_beside_and_a_speck_has_one_head():
    rng = np.random.default_rng(6)
    fig = render_figure(top=(70.2, 40.4), height=140, rng=rng)
    img = fig.image.copy()
    img[54:66, 96:106] = (140, 160, 200)  # a raised hand beside the head, clear of the body
    img[30:200, 112:115] = (200, 200, 200)  # a thin pole (a lamp post) from above the head down
    img[36:40, 40:48] = (20, 20, 180)  # a speck of fluttering tape at the head's height
    m = make_motion("mog2")
    m.seed(fig.background)
    s = locate_person(img, m.apply(img), m.background(), np.r_[fig.box[:2] - 4, fig.box[2:] + 4], fig.up)
    assert s is not None and s.heads == 1 and not s.splits
    assert abs(_errors(fig, s)[0]) < 0.6


def test_grey_hair_above_a_row_that_matched_the_background_is_still_the_head():
    """Behind a still person the background is a painted-in guess; on fresh seed 11 one row of
    grey hair (MOG2: shadow) matched it across the head, 4 px below the top, and the cleaning
    opening took the thin band of hair above: a standing 1.90 m man read -3.9 cm. Where the
    background is such a guess, a gap one row tall is closed first."""
    rng = np.random.default_rng(2)
    bg = np.full((240, 160, 3), 170, np.uint8)
    fig = render_figure(height=160, background=bg, colours={"hair": (120, 120, 120)}, rng=rng)
    mask, model_bg = _mask(fig, rng)
    row = int(fig.head[1]) + 4
    x = int(fig.head[0])
    holed = mask.copy()
    holed[row, x - 6:x + 7] = 0  # the hair matched the background along this row
    guess = np.zeros(mask.shape, bool)
    x0, y0, x1, y1 = fig.box.astype(int)
    guess[y0 - 5:y1, x0:x1] = True  # where the person stood in every sample
    s = locate_person(fig.image, holed, model_bg, fig.box, fig.up, unseen=guess)
    assert abs(_errors(fig, s)[0]) < 0.5


def test_grey_hair_split_into_pieces_by_the_guess_is_still_the_head():
    """Fresh seed 107: before a painted-in guess a still man's grey hair (MOG2: shadow) fell
    apart where it matched the guess, a column through the hair and rows between hair and face,
    into pieces narrower than the head's cleaning disk; the opening took them all and his head
    top read 8.7 px low (-4.3 cm). Pieces that outlive a smaller opening and touch the head stay."""
    rng = np.random.default_rng(3)
    H = 420
    bg = np.full((H + 100, 260, 3), 170, np.uint8)
    fig = render_figure(top=(130.3, 40.4), height=H, size=(260, H + 100), background=bg,
                        colours={"hair": (120, 120, 120)}, rng=rng)
    mask, model_bg = _mask(fig, rng)
    r = 0.065 * H  # the head's radius; the face's top is 0.35 r below the hair's
    x, y = int(fig.head[0]), int(fig.head[1])
    holed = mask.copy()
    holed[y:y + int(0.5 * r), x - 2:x + 2] = 0  # a column of hair matched the guess ...
    face_top = y + int(round(0.35 * r))
    holed[face_top - 1:face_top + 1, x - int(0.6 * r):x + int(0.6 * r)] = 0  # ... and two rows above the face
    guess = np.zeros(mask.shape, bool)
    x0, y0, x1, y1 = fig.box.astype(int)
    guess[y0 - 5:y1, x0:x1] = True  # where the person stood in every sample
    s = locate_person(fig.image, holed, model_bg, fig.box, fig.up, unseen=guess)
    assert abs(_errors(fig, s)[0]) < 1.0  # 4.5 px low without


def test_head_whose_face_matched_the_background_is_kept():
    """Only the hair passed as foreground: the face and neck (there in the image, unlike the
    background) are a gap in the mask; the hair above it is still the head top. A speck as far
    above the shoulders over background-coloured pixels is not."""
    rng = np.random.default_rng(5)
    fig = render_figure(height=150, rng=rng)
    mask, bg = _mask(fig, rng)
    H = fig.sole[1] - fig.head[1]
    y0, y1 = int(fig.head[1] + 0.055 * H), int(fig.head[1] + 0.17 * H)  # hair 8 px, face and neck 17
    faceless = mask.copy()
    faceless[y0:y1] = 0
    w = fig.box[2] - fig.box[0]
    box = fig.box + np.array([-0.4 * w, 0, 0.4 * w, 0])  # a walker's box: the hair is < 1 % of it
    s = locate_person(fig.image, faceless, bg, box, fig.up)
    assert abs(_errors(fig, s)[0]) < 1.0
    hairless = faceless.copy()
    hairless[:y1] = 0  # no head at all: the shoulders are the top ...
    speck = fig.image.copy()
    speck[:y1] = bg[:y1]  # ... and above them only background, with a speck of foreground (big
    x, y = int(fig.head[0]), int(fig.head[1])  # enough to outlive the opening, too small to be kept
    hairless[y:y + 10, x - 5:x + 5] = 255  # for its size alone in this box)
    wide = fig.box + np.array([-0.8 * w, 0, 0.8 * w, 0])
    s = locate_person(speck, hairless, bg, wide, fig.up)
    assert _errors(fig, s)[0] > 0.12 * H


def test_a_head_cut_by_the_top_edge_is_cut_though_its_box_is_not():
    """A low camera tilted down sees a walker's head above the frame; the detector's box stops a
    few pixels below the top row, and on rendered video the cleaning around the head pulled the
    head top 2-8 px off the edge (a 1.85 m walker read 1.53 m): where the raw foreground runs on
    from the head top to the frame's edge the person is cut by it; a head with background above it,
    or a region inside the frame, is not. The figure below (head top 20 px above the frame, box 5 px
    below its top) is cut either way."""
    from stature.silhouette import FOREGROUND, _head_runs_out, _near_outside

    inside = np.ones((120, 60), bool)
    inside[:6] = False  # the region reaches 6 rows above the frame's top
    m = np.zeros((120, 60), np.uint8)
    m[6:110, 22:38] = FOREGROUND  # the head and body, cut flat by the frame's top (row 6)
    assert _head_runs_out(m, _near_outside(inside), 30.0, 11.0, 100.0)  # the cleaned head top 5 px below the edge
    m[6:20] = 0  # background between the frame's top and a head top at row 20
    assert not _head_runs_out(m, _near_outside(inside), 30.0, 20.0, 90.0)
    assert not _head_runs_out(m, _near_outside(np.ones_like(inside)), 30.0, 20.0, 90.0)  # the region lies inside the frame

    rng = np.random.default_rng(4)
    cut = render_figure(top=(80, -20), height=140, rng=rng)
    mask, bg = _mask(cut, rng)
    box = cut.box.copy()
    box[1] = 5  # the detector's box stops below the top row
    assert locate_person(cut.image, mask, bg, box, cut.up).touches_edge


def test_feet_cut_off_from_the_legs_and_by_the_frame_bottom_make_the_person_cut():
    """A walker near the camera, soles below the frame's bottom: the box (a track's prediction)
    stops at the knees, and the legs break a little below it (rows of dark trousers that MOG2
    called shadow in fading light). The feet beyond the break run on to the frame's bottom, so
    the person is cut by it (rendered 1.94 m walker: 1.865 m in 19 frames where they were taken
    as whole). Feet that end inside the frame do not make the person cut."""
    from stature.silhouette import SHADOW

    rng = np.random.default_rng(6)
    for top, cut in ((120.0, True), (80.0, False)):  # soles at 260 (below the 240 rows) or at 220
        fig = render_figure(top=(80, top), height=140, rng=rng)
        mask, bg = _mask(fig, rng)
        brk = int(top + 0.76 * 140)
        mask[brk:brk + 4][mask[brk:brk + 4] > 0] = SHADOW  # the break, low on the legs
        box = fig.box.copy()
        box[3] = top + 0.7 * 140  # the box stops above the break
        s = locate_person(fig.image, mask, bg, box, fig.up)
        assert s is not None and s.touches_edge == cut
        assert s.sole[1] < brk + 1  # the silhouette itself ends at the break either way



@pytest.mark.parametrize("shadow", [0.0, 0.4])
def test_ankles_of_the_grounds_grey_are_not_cut_off_as_shadow(shadow):
    """Grey trousers over grey ground look like the ground under a cast shadow (the same hue,
    darker), though MOG2 called them foreground. The cut for cast shadows under the feet took the
    ankles and so severed the shoes from the legs; with the box ending above the shoes they were
    then dropped and the sole read at the ankles (a still woman on grey pavers: 32 px high,
    +9.2 cm). The ankles stay, and a cast shadow around the soles that passed as foreground is
    still cut."""
    from stature.silhouette import FOREGROUND, SHADOW

    rng = np.random.default_rng(7)
    bg = np.full((240, 160, 3), 160, np.uint8)
    fig = render_figure(top=(80.3, 20.4), height=200, background=bg, colours={"legs": (116, 110, 104)},
                        shadow=shadow, rng=rng)  # (tall enough: silhouette.FEET_REJOIN_MIN_PX)
    mask, model_bg = _mask(fig, rng)
    x0, _, x1, y1 = fig.box.astype(int)
    legs = mask[int(fig.head[1] + 0.5 * 200):int(fig.head[1] + 0.955 * 200), x0:x1 + 1]
    assert (legs == SHADOW).mean() > 0.3  # MOG2 calls them shadow here: in the scene it did not
    legs[legs == SHADOW] = FOREGROUND
    ground = mask[y1 - 3:y1 + 4, x0 - 12:x1 + 13]
    ground[ground == SHADOW] = FOREGROUND  # the cast shadow passes as foreground too
    box = fig.box.copy()
    box[3] = fig.head[1] + 0.93 * 200  # the detector's box ends above the shoes
    s = locate_person(fig.image, mask, model_bg, box, fig.up)
    assert s is not None and not s.touches_edge
    head, sole = _errors(fig, s)
    assert abs(head) < 0.5 and abs(sole) < 0.5


def test_a_body_whose_head_is_above_the_frame_is_cut_by_it():
    """A person whose head is above the frame, the top rows of their shirt matched to the wall
    behind: the cleaning of the head region takes what is left of those rows off the frame's top
    edge, and the silhouette's top lies a few pixels under it, as wide as a chest (a still 1.78 m
    man read 1.26 m, fresh seed 71). That is cut by the frame's edge; a whole head just under the
    edge is not."""
    rng = np.random.default_rng(3)
    fig = render_figure(top=(80.0, -45.0), height=200, size=(160, 240), rng=rng)
    image = fig.image.copy()
    image[:5] = fig.background[:5]  # the shirt's top rows like the wall
    mask, bg = _mask(fig, rng)
    mask[:5] = 0
    box = np.array([fig.box[0], 6.0, fig.box[2], fig.box[3]])  # the detector's box, under the edge
    s = locate_person(image, mask, bg, box, fig.up)
    assert s is not None and s.head[1] > 4 and s.touches_edge
    whole = render_figure(top=(80.0, 5.0), height=150, size=(160, 240), rng=rng)
    mask, bg = _mask(whole, rng)
    s = locate_person(whole.image, mask, bg, whole.box, whole.up)
    assert not s.touches_edge and abs(_errors(whole, s)[0]) < 0.6


def test_people_side_by_side_in_one_box_are_split_into_one_each():
    """A detector box over two people whose pixels merged, over a track that walks beside someone:
    one candidate per head, each with its own head top and sole (within a pixel), tracked but not
    measured; over no such track the box stays one candidate."""
    from stature.candidates import Candidate
    from stature.crowding import split_pairs

    class Upright:
        def up(self, point):
            return first.up

    rng = np.random.default_rng(5)
    first, second, mask, bg = _pair(rng)
    union = np.r_[np.minimum(first.box[:2], second.box[:2]), np.maximum(first.box[2:], second.box[2:])]
    merged = Candidate(union, 0.9, "detector", locate_person(second.image, mask, bg, union, first.up), "occluded")
    parts = split_pairs(second.image, mask, bg, [merged], Upright(), together=union[None])
    assert len(parts) == 2 and all(p.beside and p.reason == "occluded" and p.silhouette.heads == 1 for p in parts)
    for p, fig in zip(sorted(parts, key=lambda p: p.silhouette.head[0]), (first, second)):
        head_err, sole_err = _errors(fig, p.silhouette)
        assert abs(head_err) < 1.0 and abs(sole_err) < 1.0
    assert split_pairs(second.image, mask, bg, [merged], Upright(), together=np.zeros((0, 4))) == [merged]



def test_people_side_by_side_with_daylight_between_them_are_seen_apart():
    """Two people side by side whose boxes overlap (grown as a detector's are) but whose pixels
    stay 4 px apart: seen apart, each with its own head top and sole (within a pixel), and each
    candidate knows the other as apart from it (to be measured, though tracked as crowded); 2.6 px
    apart: too close to tell (APART_PX); their shirts touching (one blob): not apart, and both
    occluded."""
    from stature.candidates import Candidate
    from stature.motion import enlarge_boxes
    from stature.frame_stages import measure_silhouettes
    from stature.pipeline import MeasureOptions
    from stature.silhouette import seen_apart

    class Upright:
        def up(self, point):
            return np.array([0.0, -1.0])

    def candidates(gap_h):
        first, second, mask, bg = _pair(np.random.default_rng(5), gap_h=gap_h)
        cands = [Candidate(enlarge_boxes(fig.box, 0.08)[0], 0.9, "detector") for fig in (first, second)]
        return first, second, measure_silhouettes(second.image, mask, bg, cands, Upright(), MeasureOptions())

    first, second, kept = candidates(0.28)
    a, b = kept
    assert seen_apart(a.silhouette, b.silhouette) and len(a.apart) == 1 and len(b.apart) == 1
    for c, fig in ((a, first), (b, second)):
        head_err, sole_err = _errors(fig, c.silhouette)
        assert abs(head_err) < 1.0 and abs(sole_err) < 1.0
    _, _, close = candidates(0.27)
    assert not seen_apart(close[0].silhouette, close[1].silhouette)
    _, _, touching = candidates(0.255)
    assert not seen_apart(touching[0].silhouette, touching[1].silhouette)
    assert [c.reason for c in touching] == ["occluded", "occluded"] and all(len(c.apart) == 0 for c in touching)


def test_a_lamp_posts_flicker_below_the_feet_is_not_the_persons():
    """A thin piece of foreground apart from the body, inside the detector's box and running on
    below it, where the frame is the background (a lamp post's edge that the video's coding made
    flicker: on vtest.avi it put a man's sole 20 px under his shoes, 2.05 m for 1.77): not the
    person's, the sole stays on the shoes. The same piece where something else is there (shoes
    cut off from the legs by a band that matched the background) is the person's."""
    from stature.silhouette import FOREGROUND

    rng = np.random.default_rng(9)
    for painted in (False, True):
        fig = render_figure(top=(80.3, 40.4), height=140, rng=rng)
        mask, bg = _mask(fig, rng)
        image = fig.image.copy()
        sole_y = int(round(fig.sole[1]))
        rows, cols = slice(sole_y + 5, sole_y + 20), slice(64, 67)  # 3 px wide, 15 tall, beside the feet
        mask[rows, cols] = FOREGROUND
        if painted:
            image[rows, cols] = (20, 20, 20)
        box = fig.box + np.array([0.0, 0.0, 0.0, 6.0])  # the detector's box ends a little low
        s = locate_person(image, mask, bg, box, fig.up)
        head_err, sole_err = _errors(fig, s)
        assert abs(head_err) < 1.0
        if painted:
            assert sole_err > 1.5  # the piece is the person's: it pulls the sole line down
        else:
            assert abs(sole_err) < 1.0  # (with the piece: 2.35 px low)


def test_pixels_touching_the_box_core_by_a_speck_are_no_person():
    """Only a speck of the region's foreground in the detector box's core, the rest beside the box
    (a CCTV stand-in frame: one pixel of a neighbour's body, bridged): no person pixels, None. An
    empty mask crashed the feet's rejoining further on (IndexError; met while trying a taller
    region under the box in session 18)."""
    from stature.silhouette import _person_components

    binary = np.zeros((111, 41), bool)
    binary[15:111, 0:13] = True  # someone beside the box ...
    binary[14, 13] = True  # ... whose pixels, bridged, reach one pixel into its core
    img = np.full((111, 41, 3), 200, np.uint8)
    bg = np.full((111, 41, 3), 90, np.uint8)
    assert _person_components(binary, (14, 15, 28, 64), (7, 7, 36, 78), img, bg) is None
    binary[20:70, 16:26] = True  # a body in the core: that is the person
    kept = _person_components(binary, (14, 15, 28, 64), (7, 7, 36, 78), img, bg)
    assert kept is not None and kept[20:70, 16:26].all() and not kept[15:111, 0:10].any()


def test_a_rolled_person_with_arms_out_is_cut_by_the_bottom_only_where_their_pixels_are():
    """On a rolled view the person's box in the upright region has a corner lower in the image than
    any of their pixels (arms held out: width x sin(roll)). Shoes 15 px above the bottom of a
    720-row frame are not cut by it (a rendered man 125 px wide at 5 deg, shoes 4.5 px above the
    bottom, was "cut" in 150 of 170 frames); soles below the bottom are."""
    import cv2

    for top, cut in ((566, False), (590, True)):
        rng = np.random.default_rng(3)
        fig = render_figure(top=(80, top), height=140, roll_deg=8.0, size=(160, 720), rng=rng)
        up = fig.up / np.linalg.norm(fig.up)
        across = np.array([-up[1], up[0]])
        shoulder = fig.head - 0.22 * 140 * up
        arms = np.array([shoulder + s * 60 * across + t * 5 * up for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        cv2.fillConvexPoly(fig.image, np.round(arms).astype(np.int32), (40, 40, 180))  # the shirt's colour
        mask, bg = _mask(fig, rng)
        box = np.array([arms[:, 0].min(), fig.box[1], arms[:, 0].max(), top + 0.7 * 140])  # stops at the knees
        s = locate_person(fig.image, mask, bg, box, fig.up)
        assert s.touches_edge == cut
        if not cut:
            assert s.box[3] > 713 and abs(s.sole[1] - fig.sole[1]) < 0.5  # the corner's, not the shoes'


def test_a_detectors_box_that_runs_on_to_the_frames_bottom_just_under_the_shoes_cuts_only_among_others():
    """The detector's box often runs on to the frame's last row when the shoes are a few pixels
    above it (fresh 103-4: shoes 7-11 px above the bottom of 720 rows, 275 px tall, never
    measured). Shoes 6 px above the bottom of a figure 150 px tall, its box to the last row: whole
    when no other box is near it, cut when one is (a pair's merged legs may reach down there); shoes
    15 px above the bottom (10 % of the height) under a box to the last row: cut, alone too."""
    from stature.candidates import Candidate
    from stature.frame_stages import measure_silhouettes
    from stature.pipeline import MeasureOptions

    class Upright:
        def up(self, point):
            return np.array([0.0, -1.0])

    for lift, whole in ((6.0, True), (15.0, False)):
        rng = np.random.default_rng(7)
        fig = render_figure(top=(60.3, 240 - 150 - lift), height=150, size=(320, 240), rng=rng)
        mask, bg = _mask(fig, rng)
        box = np.r_[fig.box[0] - 4, fig.box[1] - 3, fig.box[2] + 4, 240.0]
        s = locate_person(fig.image, mask, bg, box, fig.up)
        assert s.touches_edge and s.box_cut_only == whole
        alone = measure_silhouettes(fig.image, mask, bg, [Candidate(box, 0.9, "detector")], Upright(),
                                     MeasureOptions())
        assert [c.reason for c in alone] == ["" if whole else "cut by edge"]
        if whole:
            assert abs(_errors(fig, alone[0].silhouette)[1]) < 1.0  # the sole, to the pixel
            other = render_figure(top=(112.3, 40.0), height=150, size=(320, 240), background=fig.image, rng=rng)
            mask, bg = _mask(Figure(other.image, fig.background, other.head, other.sole, other.up, other.box), rng)
            near = np.r_[other.box[:2] - [4, 3], other.box[2:] + [4, 3]]  # 2 px of ground between the boxes
            both = measure_silhouettes(other.image, mask, bg, [Candidate(box, 0.9, "detector"),
                                                                Candidate(near, 0.9, "detector")], Upright(),
                                        MeasureOptions())
            assert both[0].reason == "cut by edge"
