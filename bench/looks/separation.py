"""Offline separation of person descriptors on vtest.avi against tests/data/vtest_people.json:
how well a descriptor tells the same person (other frames) from someone else - ROC AUC over pairs
(all, and both in dark or grey tops), distance percentiles, nearest-neighbour re-identification
(>= 30 frames apart) - for single boxes and for 10-frame means (as the tracker averages).

python bench/looks/separation.py [names...]   ("baseline": stature.appearance as it is; the other
names are the candidates in descriptors.py, and "backbone L[/P]" the detector network's features,
backbone.py)
Crops (box + foreground mask from a median background) are cached in .cache/looks/crops.pkl:
  single: every labelled box (not hidden/shared, no overlap with another labelled box)
  track:  the same boxes with the 10 frames f..f+9 (boxes interpolated to f+10), mean descriptor
"""
import os
import pickle
import sys
import time

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "src"))
sys.path.insert(0, HERE)
import json  # noqa: E402

sys.path.insert(0, os.path.join(HERE, "..", "..", "tests"))
from _real_media import vtest_path  # noqa: E402
from stature.evaluation import box_iou as iou  # noqa: E402

VIDEO = vtest_path()
TRUTH = os.path.join(HERE, "..", "..", "tests", "data", "vtest_people.json")
CACHE = os.path.join(HERE, "..", "..", ".cache", "looks", "crops.pkl")
THRESH = 30


def build():
    truth = json.load(open(TRUTH))
    frames = {int(k): v for k, v in truth["frames"].items()}
    cap = cv2.VideoCapture(VIDEO)
    allf = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        allf.append(f)
    n = len(allf)
    bg = np.median(np.stack(allf[:: max(1, n // 50)]), axis=0).astype(np.uint8)
    # valid boxes per labelled frame
    valid = {}
    for f, people in frames.items():
        for i, p in enumerate(people):
            if p.get("hidden") or p.get("shared"):
                continue
            if any(iou(p["box"], q["box"]) > 0 for j, q in enumerate(people) if j != i):
                continue
            valid[(f, p["person"])] = np.array(p["box"], float)
    kernel = np.ones((3, 3), np.uint8)

    def crop(fi, box):
        frame = allf[fi]
        h, w = frame.shape[:2]
        x0, y0, x1, y1 = int(max(0, np.floor(box[0]))), int(max(0, np.floor(box[1]))), int(min(w, np.ceil(box[2]))), int(min(h, np.ceil(box[3])))
        c = frame[y0:y1, x0:x1].copy()
        d = cv2.absdiff(c, bg[y0:y1, x0:x1]).max(axis=2)
        m = cv2.morphologyEx((d > THRESH).astype(np.uint8), cv2.MORPH_OPEN, kernel)
        return c, m

    single, track = [], []
    for (f, person), box in sorted(valid.items()):
        single.append((f, person, crop(f, box)))
        nxt = valid.get((f + 10, person))
        if nxt is None or f + 10 >= n:
            continue
        others = [np.array(q["box"], float) for q in frames[f] if q["person"] != person]
        ok, crops = True, []
        for k in range(10):
            b = box + (nxt - box) * k / 10
            crops.append(crop(f + k, b))
        track.append((f, person, crops))
    os.makedirs(os.path.dirname(CACHE), exist_ok=True)
    pickle.dump({"single": single, "track": track}, open(CACHE, "wb"))


def auc(same, diff):
    from scipy.stats import rankdata
    allv = np.concatenate([same, diff])
    ranks = rankdata(allv)
    r_same = ranks[: len(same)].sum()
    u = r_same - len(same) * (len(same) + 1) / 2
    return 1.0 - u / (len(same) * len(diff))  # P(d_same < d_diff)


def evaluate(D, frames, persons, gap=30, dark=None):
    """D: (N, N) distance matrix; dark: boxes of uncoloured torsos (AUC over dark-dark pairs too)."""
    fr = np.asarray(frames)
    pe = np.asarray(persons)
    iu = np.triu_indices(len(fr), 1)
    diff_frame = fr[iu[0]] != fr[iu[1]]
    samep = (pe[iu[0]] == pe[iu[1]])[diff_frame]
    d = D[iu][diff_frame]
    ok = np.isfinite(d)
    a = auc(d[samep & ok], d[~samep & ok])
    dk = (dark[iu[0]] & dark[iu[1]])[diff_frame]
    a_dark = auc(d[samep & ok & dk], d[~samep & ok & dk])
    ps = np.percentile(d[samep & ok], [10, 50, 90])
    pd = np.percentile(d[~samep & ok], [10, 50, 90])
    hits = tot = 0
    far = np.abs(fr[:, None] - fr[None, :]) >= gap
    for i in range(len(fr)):
        row = np.where(far[i] & np.isfinite(D[i]), D[i], np.inf)
        # only count boxes whose person is seen elsewhere far away
        if not np.any(far[i] & (pe == pe[i])):
            continue
        tot += 1
        hits += pe[np.argmin(row)] == pe[i]
    return a, ps, pd, hits / max(tot, 1), a_dark


def run(name, spec, data, quiet=False):
    describe, dist = spec
    single = data["single"]
    t0 = time.perf_counter()
    X = np.array([describe(c, m) for _, _, (c, m) in single])
    per_box = (time.perf_counter() - t0) / len(single) * 1e3
    fr = [f for f, _, _ in single]
    pe = [p for _, p, _ in single]
    r1 = evaluate(dist(X, X), fr, pe, dark=DARK["single"])
    tr = data["track"]
    Xt = []
    for _, _, crops in tr:
        ds = np.array([describe(c, m) for c, m in crops])
        ds = ds[np.all(np.isfinite(ds), axis=1)]
        Xt.append(ds.mean(axis=0) if len(ds) else np.full(X.shape[1], np.nan))
    Xt = np.array(Xt)
    r2 = evaluate(dist(Xt, Xt), [f for f, _, _ in tr], [p for _, p, _ in tr], dark=DARK["track"])
    line = (f"{name:28s} dim {X.shape[1]:4d} {per_box:5.2f} ms | AUC {r1[0]:.3f} dark {r1[4]:.3f} reid {r1[3]:.3f} "
            f"same {r1[1][0]:.2f}/{r1[1][1]:.2f}/{r1[1][2]:.2f} diff {r1[2][0]:.2f}/{r1[2][1]:.2f}/{r1[2][2]:.2f} "
            f"| 10f: AUC {r2[0]:.3f} dark {r2[4]:.3f} reid {r2[3]:.3f} same {r2[1][1]:.2f}/{r2[1][2]:.2f} diff {r2[2][0]:.2f}/{r2[2][1]:.2f}")
    print(line, flush=True)
    return r1, r2


if __name__ == "__main__":
    if not os.path.exists(CACHE):
        build()
    data = pickle.load(open(CACHE, "rb"))
    print(f"{len(data['single'])} boxes, {len(set(p for _, p, _ in data['single']))} people, "
          f"{len(data['track'])} 10-frame windows")
    import descriptors as D
    from stature import appearance as A
    bd = D.baseline()[0]
    DARK = {"single": np.array([A.colourfulness(bd(c, m)) < 0.25 if np.all(np.isfinite(bd(c, m))) else False
                                for _, _, (c, m) in data["single"]])}
    DARK["track"] = np.array([np.nanmean([A.colourfulness(bd(c, m)) for c, m in crops]) < 0.25
                              for _, _, crops in data["track"]])
    print("dark boxes", DARK["single"].sum(), "dark windows", DARK["track"].sum())
    names = sys.argv[1:] or list(D.SPECS)
    for nm in names:
        if nm.startswith("backbone"):  # the detector network's own features (backbone.py)
            import backbone
            run(nm, backbone.spec_for(nm), data)
        else:
            run(nm, D.SPECS[nm], data)
