"""Candidate descriptors: each (describe(crop, mask) -> vector, dist(X, Y) -> matrix)."""
import cv2
import numpy as np

from stature import appearance as A


def baseline():
    def d(c, m):
        return A.describe(c, np.array([[0, 0, c.shape[1], c.shape[0]]]), m)[0]
    return d, A.distances


# ---------------------------------------------------------------- generic part-based builder
def hellinger(X, Y):
    ra, rb = np.sqrt(np.clip(X, 0, None)), np.sqrt(np.clip(Y, 0, None))
    return np.sqrt(np.clip(1 - ra @ rb.T, 0, 1))


def euclid(X, Y, scale):
    d = np.sqrt(np.clip((X ** 2).sum(1)[:, None] + (Y ** 2).sum(1)[None] - 2 * X @ Y.T, 0, None))
    return np.minimum(d / scale, 1.0)


class Feat:
    kind = "hist"
    scale = 1.0
    size = 0

    def __call__(self, px):
        raise NotImplementedError


class HueGrey(Feat):
    def __init__(self, hb=12, gb=5, smin=60, vmin=50):
        self.hb, self.gb, self.smin, self.vmin = hb, gb, smin, vmin
        self.size = hb + gb

    def __call__(self, px):
        hsv = px["hsv"]
        col = (hsv[:, 1] >= self.smin) & (hsv[:, 2] >= self.vmin)
        h = np.bincount(hsv[col, 0] * self.hb // 180, minlength=self.hb)
        g = np.bincount(np.minimum(hsv[~col, 2] * self.gb // 256, self.gb - 1), minlength=self.gb)
        v = np.concatenate([h, g]).astype(float)
        return v / v.sum()


def _lab_bins(px, lb, ab, r, rel):
    """Per pixel: the lightness bin (of ``lb``; relative to the person's median with ``rel``) and
    the a*, b* bins (of ``ab`` each over 128 +- ``r``)."""
    lab = px["lab"].astype(float)
    L = lab[:, 0]
    if rel:
        L = np.clip((L - px["Lmed"]) / 80 + 0.5, 0, 0.999) * 256
    li = np.minimum((L * lb / 256).astype(int), lb - 1)
    ai = np.clip(((lab[:, 1] - 128 + r) * ab / (2 * r)).astype(int), 0, ab - 1)
    bi = np.clip(((lab[:, 2] - 128 + r) * ab / (2 * r)).astype(int), 0, ab - 1)
    return li, ai, bi


class LabHist(Feat):
    """3-D L x a x b histogram; a, b over 128 +- r; L absolute or relative to the person's median L."""

    def __init__(self, lb=4, ab=4, r=24, rel=False, lrange=None):
        self.lb, self.ab, self.r, self.rel = lb, ab, r, rel
        self.size = lb * ab * ab

    def __call__(self, px):
        li, ai, bi = _lab_bins(px, self.lb, self.ab, self.r, self.rel)
        v = np.bincount((li * self.ab + ai) * self.ab + bi, minlength=self.size).astype(float)
        return v / v.sum()


class ABHistPlusL(Feat):
    """a*b* 2-D histogram (ab x ab) concatenated with an L histogram (lb), halves weighted equally."""

    def __init__(self, lb=6, ab=5, r=20, rel=False):
        self.lb, self.ab, self.r, self.rel = lb, ab, r, rel
        self.size = lb + ab * ab

    def __call__(self, px):
        li, ai, bi = _lab_bins(px, self.lb, self.ab, self.r, self.rel)
        hl = np.bincount(li, minlength=self.lb).astype(float)
        hab = np.bincount(ai * self.ab + bi, minlength=self.ab * self.ab).astype(float)
        return np.concatenate([hl / hl.sum(), hab / hab.sum()]) / 2


class HSHist(Feat):
    """hue x saturation for coloured pixels (S >= smin), value bins for the rest."""

    def __init__(self, hb=8, sb=2, gb=5, smin=40, vmin=40):
        self.hb, self.sb, self.gb, self.smin, self.vmin = hb, sb, gb, smin, vmin
        self.size = hb * sb + gb

    def __call__(self, px):
        hsv = px["hsv"]
        col = (hsv[:, 1] >= self.smin) & (hsv[:, 2] >= self.vmin)
        si = np.minimum((hsv[col, 1] - self.smin) * self.sb // (256 - self.smin), self.sb - 1)
        h = np.bincount((hsv[col, 0] * self.hb // 180) * self.sb + si, minlength=self.hb * self.sb)
        g = np.bincount(np.minimum(hsv[~col, 2] * self.gb // 256, self.gb - 1), minlength=self.gb)
        v = np.concatenate([h, g]).astype(float)
        return v / v.sum()


class LabMoments(Feat):
    kind = "vec"

    def __init__(self, scale=25.0, std=True, rel=False):
        self.scale, self.std, self.rel = scale, std, rel
        self.size = 6 if std else 3

    def __call__(self, px):
        lab = px["lab"].astype(float)
        mu = lab.mean(0)
        if self.rel:
            mu[0] -= px["Lmed"]
        out = [mu]
        if self.std:
            out.append(lab.std(0))
        return np.concatenate(out)


class Hog(Feat):
    def __init__(self, bins=8, signed=False):
        self.bins, self.signed = bins, signed
        self.size = bins

    def __call__(self, px):
        gx, gy, keep = px["gx"], px["gy"], px["keep"]
        mag = np.hypot(gx, gy)[keep]
        ang = np.arctan2(gy, gx)[keep]
        period = 2 * np.pi if self.signed else np.pi
        idx = np.minimum(((ang % period) / period * self.bins).astype(int), self.bins - 1)
        v = np.bincount(idx, weights=mag, minlength=self.bins) + 1e-6
        return v / v.sum()


class Width(Feat):
    """Silhouette width at this band (share of the box's width that is foreground, median row)."""
    kind = "vec"

    def __init__(self, scale=0.3):
        self.scale = scale
        self.size = 1

    def __call__(self, px):
        return np.array([px["width"]])


class Parts:
    def __init__(self, parts, feats, centre=0.6, weights=None, min_pixels=12):
        self.parts, self.feats, self.centre, self.min_pixels = parts, feats, centre, min_pixels
        self.weights = weights or [1.0] * len(feats)
        self.blocks = []
        o = 0
        for _ in parts:
            for f, w in zip(feats, self.weights):
                self.blocks.append((slice(o, o + f.size), f, w))
                o += f.size
        self.size = o

    def describe(self, c, m):
        h, w = c.shape[:2]
        side = 0.5 * (1 - self.centre) * w
        a, b = int(round(side)), int(round(w - side))
        lab_full = cv2.cvtColor(c, cv2.COLOR_BGR2LAB)
        need_hsv = any(isinstance(f, (HueGrey, HSHist)) for f in self.feats)
        need_grad = any(isinstance(f, Hog) for f in self.feats)
        hsv_full = cv2.cvtColor(c, cv2.COLOR_BGR2HSV) if need_hsv else None
        if need_grad:
            g = cv2.cvtColor(c, cv2.COLOR_BGR2GRAY).astype(np.float32)
            gx_full, gy_full = cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1)
        mc = m[:, a:b] > 0
        Lmed = float(np.median(lab_full[:, a:b, 0][mc])) if mc.sum() > 20 else 128.0
        out = []
        for top, bottom in self.parts:
            y0, y1 = int(round(top * h)), int(round(bottom * h))
            if b - a < 2 or y1 - y0 < 2:
                return np.full(self.size, np.nan)
            keep = m[y0:y1, a:b] > 0
            if keep.sum() < self.min_pixels:
                return np.full(self.size, np.nan)
            px = {"lab": lab_full[y0:y1, a:b][keep], "Lmed": Lmed, "keep": keep}
            if need_hsv:
                px["hsv"] = hsv_full[y0:y1, a:b][keep].astype(int)
            if need_grad:
                px["gx"], px["gy"] = gx_full[y0:y1, a:b], gy_full[y0:y1, a:b]
            px["width"] = float(np.median((m[y0:y1] > 0).mean(1)))
            for f in self.feats:
                out.append(f(px))
        return np.concatenate(out)

    def dist(self, X, Y):
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        D = np.zeros((len(X), len(Y)))
        W = 0
        for s, f, w in self.blocks:
            d = hellinger(X[:, s], Y[:, s]) if f.kind == "hist" else euclid(X[:, s], Y[:, s], f.scale)
            D += w * d
            W += w
        bad = ~np.all(np.isfinite(X), 1)[:, None] | ~np.all(np.isfinite(Y), 1)[None, :]
        D[bad] = np.nan
        return D / W

    def spec(self):
        return self.describe, self.dist


P2 = ((0.15, 0.5), (0.55, 0.9))
P4 = ((0.05, 0.18), (0.18, 0.5), (0.52, 0.72), (0.72, 0.92))
P5 = ((0.04, 0.16), (0.16, 0.33), (0.33, 0.5), (0.52, 0.72), (0.72, 0.92))
P3 = ((0.15, 0.5), (0.52, 0.72), (0.72, 0.92))

SPECS = {
    "baseline": baseline(),
    "p2 huegrey": Parts(P2, [HueGrey()]).spec(),
    "p4 huegrey": Parts(P4, [HueGrey()]).spec(),
    "p5 huegrey": Parts(P5, [HueGrey()]).spec(),
    "p2 huegrey s30v30": Parts(P2, [HueGrey(smin=30, vmin=30)]).spec(),
    "p2 huegrey 8/8": Parts(P2, [HueGrey(8, 8)]).spec(),
    "p2 hs 8x2+5": Parts(P2, [HSHist()]).spec(),
    "p2 lab 4x4x4": Parts(P2, [LabHist()]).spec(),
    "p2 lab 4x4x4 rel": Parts(P2, [LabHist(rel=True)]).spec(),
    "p2 lab 6x3x3": Parts(P2, [LabHist(6, 3)]).spec(),
    "p2 L6+ab5": Parts(P2, [ABHistPlusL()]).spec(),
    "p2 L6+ab5 rel": Parts(P2, [ABHistPlusL(rel=True)]).spec(),
    "p4 lab 4x4x4": Parts(P4, [LabHist()]).spec(),
    "p4 L6+ab5": Parts(P4, [ABHistPlusL()]).spec(),
    "p2 moments": Parts(P2, [LabMoments()]).spec(),
    "p5 moments": Parts(P5, [LabMoments()]).spec(),
    "p2 hog": Parts(P2, [Hog()]).spec(),
    "p4 hog": Parts(P4, [Hog()]).spec(),
    "p4 width": Parts(P4, [Width()]).spec(),
}

SPECS2 = {
    "p2 L6+ab5 r30": Parts(P2, [ABHistPlusL(r=30)]).spec(),
    "p2 L6+ab5 r12": Parts(P2, [ABHistPlusL(r=12)]).spec(),
    "p2 L8+ab5": Parts(P2, [ABHistPlusL(lb=8)]).spec(),
    "p2 L6+ab7": Parts(P2, [ABHistPlusL(ab=7)]).spec(),
    "p2 L4+ab4": Parts(P2, [ABHistPlusL(lb=4, ab=4)]).spec(),
    "p3 L6+ab5": Parts(P3, [ABHistPlusL()]).spec(),
    "p2 L6+ab5 + huegrey": Parts(P2, [ABHistPlusL(), HueGrey(smin=30, vmin=30)]).spec(),
    "p2 L6+ab5 + hog .3": Parts(P2, [ABHistPlusL(), Hog()], weights=[1, 0.3]).spec(),
    "p2 L6+ab5 + mom .3": Parts(P2, [ABHistPlusL(), LabMoments(scale=40)], weights=[1, 0.3]).spec(),
    "p2 L6+ab5 c0.4": Parts(P2, [ABHistPlusL()], centre=0.4).spec(),
    "p2 L6+ab5 c0.8": Parts(P2, [ABHistPlusL()], centre=0.8).spec(),
}
SPECS.update(SPECS2)


class ABHistPlusLw(ABHistPlusL):
    def __init__(self, lw=0.5, **k):
        super().__init__(**k)
        self.lw = lw

    def __call__(self, px):
        v = super().__call__(px) * 2
        return np.concatenate([v[:self.lb] * self.lw, v[self.lb:] * (1 - self.lw)])


SPECS3 = {
    "p2 L10+ab5": Parts(P2, [ABHistPlusL(lb=10)]).spec(),
    "p2 L8+ab5 r16": Parts(P2, [ABHistPlusL(lb=8, r=16)]).spec(),
    "p2 L8+ab6 r18": Parts(P2, [ABHistPlusL(lb=8, ab=6, r=18)]).spec(),
    "p2 L8+ab5 lw.35": Parts(P2, [ABHistPlusLw(lw=0.35, lb=8)]).spec(),
    "p2 L8+ab5 lw.65": Parts(P2, [ABHistPlusLw(lw=0.65, lb=8)]).spec(),
    "p2' L8+ab5 (.12-.5,.52-.92)": Parts(((0.12, 0.5), (0.52, 0.92)), [ABHistPlusL(lb=8)]).spec(),
    "p2'' L8+ab5 (.15-.45,.55-.85)": Parts(((0.15, 0.45), (0.55, 0.85)), [ABHistPlusL(lb=8)]).spec(),
}
SPECS.update(SPECS3)
