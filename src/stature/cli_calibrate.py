"""`stature calibrate`: a marker video, a known camera (CAMERA.json), walkers of known height, or a
marker video refined by walkers -> CAL.json, and a short summary on stdout."""

from __future__ import annotations

from .calibration import Calibration, MarkerSpec, calibrate_video, camera_calibration, parse_intrinsics, read_json_file
from .errors import UserError
from .files import check_outputs


def load_camera_file(path: str, expect_size=None) -> Calibration:
    """A calibration holding the camera of CAMERA.json in OpenCV's terms (image_size, K, dist,
    rvec, tvec; world -> camera)."""
    return camera_calibration(read_json_file(path, "camera"), path, expect_size)


def load_intrinsics_file(path: str):
    """K.json with ``K`` (3x3) and ``dist`` (and optionally ``image_size``), e.g. from a checkerboard."""
    data = read_json_file(path, "intrinsics")
    if not isinstance(data, dict) or "K" not in data:
        raise UserError(f"intrinsics file {path} must be a JSON object with \"K\" (3x3) and \"dist\"")
    try:
        K, dist, size = parse_intrinsics(data)
    except UserError as err:
        raise UserError(f"intrinsics file {path}: {str(err).removeprefix('intrinsics: ')}") from None
    return {"K": K, "dist": dist, "image_size": size}


def calibration_from_args(args) -> Calibration:
    if not (args.video or args.camera or args.walkers):
        raise UserError("give a marker VIDEO (with --marker-size and --marker-margin), --camera CAMERA.json "
                        "or --walkers WALKERS.csv --image-size WxH")
    if not args.video:
        for flag, value in (("--intrinsics", args.intrinsics), ("--rule", args.rule),
                            ("--marker-size", args.marker_size)):
            if value is not None:
                raise UserError(f"{flag} goes with a marker VIDEO")
    cal = None
    if args.video:
        if args.marker_size is None:
            raise UserError("calibrating from a marker video needs --marker-size (the marker's side in metres)")
        if args.marker_margin is None and not args.marker_on_floor:
            raise UserError("calibrating from a marker video needs --marker-margin (height of the marker's lower "
                            "edge above the ground in metres; 0 if it touches the ground) or --marker-on-floor")
        marker = MarkerSpec(args.marker_size, args.marker_margin or 0.0, args.dictionary, args.marker_id,
                            args.marker_on_floor)
        intrinsics = load_intrinsics_file(args.intrinsics) if args.intrinsics else None
        cal = calibrate_video(args.video, marker, rule=args.rule, intrinsics=intrinsics, quiet=args.quiet,
                              solve_camera=args.camera is None)
    if args.camera:
        known = load_camera_file(args.camera, expect_size=cal.image_size if cal else None)
        if cal is None:
            cal = known
        else:
            cal.source["camera"] = args.camera
            cal.camera, cal.camera_report = known.camera, known.camera_report
    if args.walkers:
        from .walkers import calibrate_from_walkers

        size = args.image_size or (cal.image_size if cal else None)
        if cal is not None and args.image_size and tuple(args.image_size) != tuple(cal.image_size):
            raise UserError(f"--image-size {args.image_size[0]}x{args.image_size[1]} differs from the "
                            f"calibration's {cal.image_size[0]}x{cal.image_size[1]}")
        cal = calibrate_from_walkers(args.walkers, size, base=cal)
    return cal


def cmd_calibrate(args) -> int:
    check_outputs({"--output": args.output}, {"the marker video": args.video, "the camera file": args.camera,
                                              "the intrinsics file": args.intrinsics, "the walkers file": args.walkers})
    cal = calibration_from_args(args)
    cal.save(args.output)
    print(summary(cal, args.output))
    return 0


def _pm(report: dict, name: str, fmt: str, unit: str = "") -> str:
    value = (report.get("solved") or {}).get(name)
    if value is None:
        return ""
    sigma = (report.get("sigmas") or {}).get(name)
    text = format(value, fmt) + (f" ± {format(sigma, fmt)}" if sigma else " (fixed)")
    return text + unit


def summary(cal: Calibration, output: str) -> str:
    """A few human lines: source, rules with leave-one-out RMS, the camera with 1-sigma, warnings."""
    src = cal.source or {}
    lines = [f"wrote {output}  ({cal.image_size[0]}x{cal.image_size[1]}, from {src.get('kind', '?')})"]
    if cal.marker is not None and cal.observations:
        m = cal.marker
        lines.append(f"marker {m.dictionary} id {m.marker_id}, {m.size_m:g} m, "
                     + ("on the floor" if m.on_floor else f"lower edge {m.margin_m:g} m above the ground")
                     + f": {len(cal.observations)} of {src.get('frames_read', '?')} frames")
    if cal.rules:
        mean_cf = sum(o["cf"] for o in cal.observations) / max(1, len(cal.observations))
        lines.append("function rules Cf(ground distance px), leave-one-out RMS:")
        for name, fit in cal.rules.items():
            mark = "  <- chosen" if name == cal.chosen_rule else ""
            rel = f" ({fit['loo_rms'] / mean_cf:.1%})" if mean_cf else ""
            lines.append(f"  {name:14s} {fit['loo_rms']:.3e} m/px{rel}{mark}")
        if cal.valid_range_px:
            lo, hi = cal.valid_range_px
            lines.append(f"valid ground distances: {lo:.0f}..{hi:.0f} px from the frame's bottom")
        if abs(cal.rule_roll_deg) >= 0.5:
            lines.append(f"the camera is rolled: distances are taken in the frame turned {cal.rule_roll_deg:+.1f}° level")
    rep = cal.camera_report or {}
    if cal.camera is not None and rep.get("method") == "bundle-adjustment":
        parts = [f"focal {_pm(rep, 'focal_px', '.1f', ' px')}", f"pitch {_pm(rep, 'pitch_deg', '.2f', '°')}",
                 f"roll {_pm(rep, 'roll_deg', '.2f', '°')}", f"height {_pm(rep, 'camera_height_m', '.3f', ' m')}",
                 f"k1 {_pm(rep, 'k1', '.3f')}", f"k2 {_pm(rep, 'k2', '.3f')}"]
        lines.append("camera: " + ", ".join(parts))
        if rep.get("principal_point_solved"):
            lines.append(f"  principal point ({_pm(rep, 'cx_px', '.1f')}, {_pm(rep, 'cy_px', '.1f')}) px")
        lines.append(f"  marker corners fit to {rep['residual_rms_px']:.2f} px RMS over {len(rep['frames_adjusted'])} "
                     f"frames ({len(rep['frames_rejected'])} rejected)")
    elif cal.camera is not None:
        a = cal.camera.angles_deg()
        lines.append(f"camera ({rep.get('method', 'given')}): focal {cal.camera.focal_px:.1f} px, pitch "
                     f"{a['pitch_deg']:.2f}°, roll {a['roll_deg']:.2f}°, height {cal.camera.height_m:.3f} m")
    elif rep.get("error"):
        lines.append(f"camera: not solved ({rep['error']})")
    for w in rep.get("warnings") or []:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
