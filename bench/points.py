"""Held-out benchmark of walker calibration + point measurement on simulated hand marks.

Protocol (after Li, Nguyen and Jeong, EURASIP JIVP 2015): 9 cameras (1280x720 and 720x480),
11 people of 164.5-184.5 cm walking through each view, 5-30 hand-marked head/foot pairs each
(~1.5 px noise, integer pixels, a gross slip in some pairs, a gait dip of 0-4 cm). Each camera
is calibrated from one person alone (their known standing height) and the ten others are
measured; every person takes the calibrator's role once. Printed: per camera MAE and worst
absolute error, overall MAE, worst, and the 95 % intervals' coverage.

    python bench/points.py                   # the protocol above
    python bench/points.py --measure pooled  # the ten measured together (they all refine the camera)
    python bench/points.py --measure fixed   # the walker's camera as it is (no refinement)
    python bench/points.py --lean 0.03       # plus 3 cm head-over-foot sway per pair
    python bench/points.py --no-gait-model   # calibrate and measure ignoring the gait dip
    python bench/points.py --standing max    # standing height = max of the pairs (reads high)

People walk straight through the view (from one side of the visible ground to the other) and are
marked where at least 12 % of the image tall. A calibration the library refuses (one walker seen
at one distance, or fixing the camera too loosely) is counted under "refused": its camera's ten
measurements are then missing from the table, as they would be in practice.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small matrices: threads only cost time on a shared machine

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

from _walker_sim import fov_focal, simulate_walk  # noqa: E402

from stature.calibration import Calibration  # noqa: E402
from stature.camera import Camera  # noqa: E402
from stature.errors import UserError  # noqa: E402
from stature.points import NO_GAIT, GaitModel, measure_points, points_from_rows  # noqa: E402
from stature.walkers import camera_parameters, fit_walkers  # noqa: E402

# (image size, horizontal field of view deg, camera height m, tilt deg, roll deg, k1)
CAMERAS = [
    ((1280, 720), 70, 3.0, 15, 1.0, 0.0),
    ((1280, 720), 90, 2.5, 8, -2.0, -0.05),
    ((1280, 720), 60, 4.5, 25, 0.5, 0.0),
    ((1280, 720), 80, 6.0, 35, 3.0, 0.0),
    ((1280, 720), 55, 8.0, 30, -1.0, 0.0),
    ((720, 480), 65, 2.8, 12, 0.0, 0.0),
    ((720, 480), 75, 3.5, 20, -3.0, -0.03),
    ((720, 480), 50, 5.0, 18, 2.0, 0.0),
    ((720, 480), 60, 6.0, 32, -1.5, 0.0),
]
REFUSALS: list[str] = []
QUALITY: list[tuple[float, float]] = []  # per calibration: view_height_sigma median, MAE of its measurements
HEIGHTS = np.round(np.linspace(1.645, 1.845, 11), 4)


def people_for(camera: Camera, rng, args) -> list:
    walks = []
    for i, height in enumerate(HEIGHTS):
        amp = rng.uniform(*args.gait) if args.gait[1] > 0 else None
        n_pairs = int(rng.integers(5, 31))
        n_out = int(rng.random() < args.outlier_rate * n_pairs)
        walks.append(simulate_walk(camera, height, n_pairs, rng, person=f"p{i + 1}", noise_px=args.noise,
                                   gait_amplitude_m=amp, lean_sigma_m=args.lean, n_outliers=n_out,
                                   min_height_px=args.min_height_px, through=not args.random_paths))
    return walks


def run_camera(spec, rng, args, gait: GaitModel, standing_stat: str):
    size, hfov, height, tilt, roll, k1 = spec
    camera = Camera.from_pose(size, fov_focal(size[0], hfov), height, tilt, roll, dist=(k1, 0, 0, 0, 0))
    walks = people_for(camera, rng, args)
    errors, covered, refused, cam_err = [], [], 0, []
    for i, calibrator in enumerate(walks):
        table = points_from_rows(calibrator.rows(), need_height=True, image_size=size)
        try:
            fitted, report = fit_walkers(table, size, gait=gait, camera_priors=args.priors)
        except UserError as err:
            refused += 1
            REFUSALS.append(str(err).split(":")[0].split("(")[0].strip())
            continue
        cam_err.append(camera_parameters(fitted)["camera_height_m"] - height)
        cal = Calibration(image_size=size, source={"kind": "walkers"}, camera=fitted, camera_report=report)
        others = [w for j, w in enumerate(walks) if j != i]
        if args.measure == "pooled":
            result = measure_points([r for w in others for r in w.rows(with_height=False)], cal)
            found = list(zip(others, result["people"], [result] * len(others)))
        else:
            found = []
            for w in others:
                try:
                    result = measure_points(w.rows(with_height=False), cal, refine=args.measure == "each")
                except UserError as err:
                    REFUSALS.append("measure: " + str(err).split(": ", 1)[-1].split(":")[0])
                    continue
                found.append((w, result["people"][0], result))
        start = len(errors)
        for w, person, result in found:
            if standing_stat == "mean":
                est = person["height_m"]
            else:
                pts = np.array([p["height_m"] for p in result["per_point"] if p["person"] == w.person])
                est = float(np.max(pts)) if standing_stat == "max" else float(np.percentile(pts, 90))
            errors.append(est - w.height_m)
            lo, hi = person["interval_m"]
            covered.append(lo <= w.height_m <= hi)
        view = (report.get("view_height_sigma") or {}).get("median_m", np.nan)
        QUALITY.append((view, float(np.mean(np.abs(errors[start:]))) if len(errors) > start else np.nan))
    return np.array(errors), np.array(covered), refused, np.array(cam_err)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=2015)
    p.add_argument("--noise", type=float, default=1.5, help="hand-mark noise, px (1 sigma per axis)")
    p.add_argument("--lean", type=float, default=0.0, help="head-over-foot sway, m (1 sigma per axis)")
    p.add_argument("--gait", type=float, nargs=2, default=(0.03, 0.045), metavar=("MIN", "MAX"),
                   help="per-person peak gait dip range, m (0 0: no gait)")
    p.add_argument("--outlier-rate", type=float, default=0.02, help="chance per pair of a gross slip")
    p.add_argument("--min-height-px", type=float, default=None,
                   help="smallest image height of a marked person (default 12 %% of the image height)")
    p.add_argument("--random-paths", action="store_true",
                   help="paths between two random visible points instead of walking through the view")
    p.add_argument("--no-gait-model", action="store_true", help="fit and measure as if people did not dip")
    p.add_argument("--standing", choices=["mean", "max", "p90"], default="mean",
                   help="standing height from the pairs: gait-corrected mean (default), max or 90th percentile")
    p.add_argument("--roll-prior", type=float, default=None, help="sigma (deg) of a roll ~ 0 prior")
    p.add_argument("--focal-prior", type=float, default=None, help="sigma (log) of a 65 deg field of view prior")
    p.add_argument("--measure", choices=["each", "pooled", "fixed"], default="each",
                   help="each: every person measured alone, camera refined with their pairs (default); pooled: "
                        "the ten measured together, all refining the camera; fixed: the calibration's camera as is")
    p.add_argument("--cameras", type=int, default=len(CAMERAS), help="use only the first N cameras")
    args = p.parse_args(argv)
    gait = NO_GAIT if args.no_gait_model else GaitModel()
    args.priors = {}
    if args.roll_prior:
        args.priors["roll_deg"] = (0.0, args.roll_prior)
    if args.focal_prior:
        args.priors["focal_px"] = (None, args.focal_prior)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    all_err, all_cov, all_cam = [], [], []
    print(f"{'camera':<34} {'n':>4} {'MAE cm':>7} {'worst cm':>8} {'cover':>6} {'refused':>7} {'cam h err cm':>12}")
    for spec in CAMERAS[: args.cameras]:
        err, cov, refused, cam_err = run_camera(spec, rng, args, gait, args.standing)
        size, hfov, height, tilt, roll, k1 = spec
        name = f"{size[0]}x{size[1]} fov{hfov} h{height} t{tilt} r{roll} k1={k1}"
        print(f"{name:<34} {len(err):>4} {100 * np.mean(np.abs(err)):>7.2f} {100 * np.max(np.abs(err)):>8.2f} "
              f"{100 * np.mean(cov):>5.1f}% {refused:>7} {100 * np.mean(np.abs(cam_err)):>12.1f}")
        all_err.append(err)
        all_cov.append(cov)
        all_cam.append(cam_err)
    err, cov, cam = np.concatenate(all_err), np.concatenate(all_cov), np.concatenate(all_cam)
    print(f"{'overall':<34} {len(err):>4} {100 * np.mean(np.abs(err)):>7.2f} {100 * np.max(np.abs(err)):>8.2f} "
          f"{100 * np.mean(cov):>5.1f}% {'':>7} {100 * np.mean(np.abs(cam)):>12.1f}")
    print(f"bias {100 * np.mean(err):+.2f} cm, RMSE {100 * np.sqrt(np.mean(err ** 2)):.2f} cm, "
          f"median |err| {100 * np.median(np.abs(err)):.2f} cm; {time.time() - t0:.0f} s")
    q = np.array(QUALITY)
    cuts = np.nanquantile(q[:, 0], [0, 1 / 3, 2 / 3, 1])
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        sel = (q[:, 0] >= lo) & (q[:, 0] <= hi)
        print(f"calibrations with view_height_sigma {100 * lo:.1f}-{100 * hi:.1f} cm: {int(sel.sum())}, "
              f"MAE of their measurements {100 * np.nanmean(q[sel, 1]):.2f} cm")
    for reason in sorted(set(REFUSALS)):
        print(f"refused {REFUSALS.count(reason)}x: {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
