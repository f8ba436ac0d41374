"""Scoring a RESULT against rendered truth: which reported person is which true person, errors,
misses, phantoms and interval coverage. Pure functions, no I/O (used by the demo, tests, bench)."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field

import numpy as np


def box_iou(a, b) -> float:
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    iw = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    ih = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = iw * ih
    union = (ax1 - ax0) * (ay1 - ay0) + (bx1 - bx0) * (by1 - by0) - inter
    return inter / union if union > 0 else 0.0


@dataclass
class PersonScore:
    truth_id: int
    true_height_m: float
    reported_id: int | None
    height_m: float | None
    interval_m: tuple[float, float] | None
    matched_frames: int = 0

    @property
    def error_m(self) -> float | None:
        return None if self.height_m is None else self.height_m - self.true_height_m

    @property
    def covered(self) -> bool | None:
        if self.interval_m is None:
            return None
        return self.interval_m[0] <= self.true_height_m <= self.interval_m[1]


@dataclass
class SceneScore:
    people: list[PersonScore]
    phantom_ids: list[int] = field(default_factory=list)  # reported, matching no true person
    duplicate_ids: list[int] = field(default_factory=list)  # reported, a second id for a true person

    @property
    def found(self) -> int:
        return sum(p.reported_id is not None for p in self.people)

    @property
    def abs_errors_m(self) -> list[float]:
        return [abs(p.error_m) for p in self.people if p.error_m is not None]


def score_result(result: dict, people_truth: dict, min_iou: float = 0.3) -> SceneScore:
    """Match reported people (``result["per_frame"]`` boxes) to the true people of
    ``people_truth`` (synth.render_people_video's truth) by box overlap, frame by frame; each
    reported id goes to the true person it overlaps most often."""
    truth_boxes: dict[int, list[tuple[int, list]]] = defaultdict(list)
    for row in people_truth["frames"]:
        for p in row["people"]:
            if p.get("box_px") is not None:
                truth_boxes[row["frame"]].append((p["id"], p["box_px"]))
    votes: dict[int, Counter] = defaultdict(Counter)
    for row in result.get("per_frame", []):
        best, best_iou = None, min_iou
        for tid, tbox in truth_boxes.get(row["frame"], []):
            iou = box_iou(row["box"], tbox)
            if iou > best_iou:
                best, best_iou = tid, iou
        if best is not None:
            votes[row["id"]][best] += 1
    reported = {p["id"]: p for p in result.get("people", [])}
    claims: dict[int, list[tuple[int, int]]] = defaultdict(list)  # truth id -> [(frames, reported id)]
    phantoms = []
    for rid in reported:
        if votes.get(rid):
            tid, n = votes[rid].most_common(1)[0]
            claims[tid].append((n, rid))
        else:
            phantoms.append(rid)
    people, duplicates = [], []
    for t in people_truth["people"]:
        tid = t["id"]
        mine = sorted(claims.get(tid, []), reverse=True)
        if mine:
            n, rid = mine[0]
            duplicates += [r for _, r in mine[1:]]
            rp = reported[rid]
            iv = rp.get("interval_m")
            people.append(PersonScore(tid, t["standing_height_m"], rid, rp["height_m"],
                                      tuple(iv) if iv else None, n))
        else:
            people.append(PersonScore(tid, t["standing_height_m"], None, None, None))
    return SceneScore(people, sorted(phantoms), sorted(duplicates))


def summarize(scores: list[SceneScore]) -> dict:
    errs = [e for s in scores for e in s.abs_errors_m]
    signed = [p.error_m for s in scores for p in s.people if p.error_m is not None]
    cov = [p.covered for s in scores for p in s.people if p.covered is not None]
    return {
        "people": sum(len(s.people) for s in scores),
        "found": sum(s.found for s in scores),
        "phantoms": sum(len(s.phantom_ids) for s in scores),
        "duplicates": sum(len(s.duplicate_ids) for s in scores),
        "mae_m": float(np.mean(errs)) if errs else float("nan"),
        "worst_m": float(np.max(errs)) if errs else float("nan"),
        "bias_m": float(np.mean(signed)) if signed else float("nan"),
        "covered": int(sum(cov)),
        "with_interval": len(cov),
    }
