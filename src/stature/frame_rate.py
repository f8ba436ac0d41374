"""The frame rate from how fast people walk: a check on a rate that was assumed or that a container
states wrongly. Pure functions.

Everything timed in the pipeline (how long a track may coast, how short a track is a fragment,
the step rhythm of a gait) is in seconds, so a wrong frame rate misleads it. A folder of images
has no rate (25 fps is assumed unless one is given), and a video made from such a folder often
carries its encoder's default (ffmpeg's is 25 fps). vtest.avi's frames as JPEG images, a 7 fps
sequence, read at 25 fps matched 12 of its 19 people, at 7 fps 14; with the walkers' rate (9.4
fps) 13 (session 19; with that session's final tracker 15 at 9.5 fps, 16 at 7). People walk at
1.2-1.4 m/s, so with a metric camera the walkers' speeds at the rate read tell the rate:
``rate read x TYPICAL_WALK_MPS / their median speed``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TYPICAL_WALK_MPS = 1.3  # free walking speed of adults (1.2-1.4 m/s in pedestrian studies)
MIN_USED_FRAMES = 10  # a track's speed counts from this many used frames on
# how far (a factor either way) the walkers' rate may be from the rate read before it is taken, and
# how many walking tracks that needs: an assumed rate says nothing, a container's says something
OFF_BY = {"assumed": (1.5, 1), "container": (2.0, 3)}


@dataclass(frozen=True)
class WalkersRate:
    fps: float  # the rate at which the walkers walk TYPICAL_WALK_MPS
    walkers: int  # walking tracks it rests on
    median_speed_mps: float  # their median speed at the rate read


def from_walkers(track_speeds, fps: float, min_frames: int = MIN_USED_FRAMES) -> WalkersRate | None:
    """The frame rate at which the walking tracks walk TYPICAL_WALK_MPS. ``track_speeds``: per
    track, the walking speed of each used frame in m/s at ``fps`` (0 where standing). A track
    walks when the median of its speeds is over 0; the rate comes from the median over walking
    tracks of their medians. None without a walking track of ``min_frames`` used frames."""
    medians = [float(np.median(s)) for s in track_speeds if len(s) >= min_frames]
    walking = [m for m in medians if np.isfinite(m) and m > 0]
    if not walking:
        return None
    speed = float(np.median(walking))
    return WalkersRate(fps * TYPICAL_WALK_MPS / speed, len(walking), speed)


def to_measure_at(fps: float, source: str, estimate: WalkersRate | None) -> float | None:
    """The frame rate to measure again at, or None to keep ``fps``. ``source``: where ``fps`` came
    from, ``"given"`` (by the user: kept), ``"assumed"`` (a folder of images) or ``"container"``
    (the video file's). The walkers' rate is taken where it is more than OFF_BY's factor away and
    rests on enough walking tracks."""
    if estimate is None or source not in OFF_BY:
        return None
    factor, walkers = OFF_BY[source]
    if estimate.walkers < walkers or 1 / factor <= estimate.fps / fps <= factor:
        return None
    return round(estimate.fps, 1)
