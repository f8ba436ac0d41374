"""`stature measure-points POINTS.csv --calibration CAL.json --output RESULT.json`."""

from __future__ import annotations

from .calibration import load_calibration
from .errors import UserError
from .files import check_outputs, write_json_atomic
from .points import measure_points, read_points_csv


def cmd_measure_points(args) -> int:
    check_outputs({"--output": args.output}, {"the points file": args.points, "the calibration": args.calibration})
    calibration = load_calibration(args.calibration)
    if calibration.camera is None:
        raise UserError(f"calibration {args.calibration} has no metric camera; measure-points needs one "
                        "(calibrate with --walkers, or from a marker video that solved the camera)")
    table = read_points_csv(args.points, need_height=False, image_size=calibration.camera.image_size)
    result = measure_points(table, calibration)
    result["points_csv"] = str(args.points)
    result["calibration"]["path"] = str(args.calibration)
    write_json_atomic(args.output, result)
    for person in result["people"]:
        lo, hi = person["interval_m"]
        print(f"{person['id']}\t{person['height_m']:.3f} m\t95% {lo:.3f}-{hi:.3f} m\t{person['n_pairs']} pairs")
    for warning in result["warnings"]:
        print(f"warning: {warning}")
    return 0
