"""The `stature` command: a thin shell over the library API. User mistakes end with one line on
stderr and exit code 2; no output file is left half-written."""

from __future__ import annotations

import argparse
import os
import sys

# before numpy loads: BLAS threads only fight the decoder and the detector for the two cores
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .errors import UserError  # noqa: E402


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _image_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"image size must be WIDTHxHEIGHT, e.g. 1280x720, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return (w, h)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stature", description="Measure people's height from one static camera.")
    p.add_argument("--version", action="version", version=f"stature {__import__('stature').__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser("calibrate", help="calibrate from a marker video, a known camera, or walkers of known height")
    c.add_argument("video", nargs="?", help="video of an ArUco marker moved across the ground")
    c.add_argument("--marker-size", type=_positive_float, help="marker side length in metres (e.g. 0.236)")
    c.add_argument("--marker-margin", type=_nonneg_float, default=None,
                   help="height of the marker's lower edge above the ground, metres (e.g. 0.034)")
    c.add_argument("--marker-on-floor", action="store_true", help="the marker lies flat on the ground")
    c.add_argument("--dictionary", default="DICT_4X4_50", help="ArUco dictionary (default DICT_4X4_50)")
    c.add_argument("--marker-id", type=int, default=None, help="use only this marker id")
    c.add_argument("--rule", default=None, help="force this function rule (linear, quadratic, cubic, exponential, linear-height)")
    c.add_argument("--camera", default=None, help="CAMERA.json of a known camera (OpenCV K, dist, rvec, tvec)")
    c.add_argument("--intrinsics", default=None, help="JSON with K and dist (e.g. from a checkerboard) to use with the marker video")
    c.add_argument("--walkers", default=None, help="WALKERS.csv: head/foot points of people of known height")
    c.add_argument("--image-size", type=_image_size, default=None, help="WIDTHxHEIGHT, with --walkers")
    c.add_argument("--output", "-o", required=True, help="where to write CAL.json")
    c.add_argument("--quiet", "-q", action="store_true", help="no progress bar")

    m = sub.add_parser("measure", help="measure the people in a video")
    m.add_argument("video", help="the video, or a folder of its frames as images (JPEG, PNG, ...; in name order)")
    m.add_argument("--fps", type=_positive_float, default=None,
                   help="frames per second, where the video's own rate is wrong or missing (a folder of images: 25 unless given)")
    m.add_argument("--calibration", "-c", required=True, help="CAL.json from `stature calibrate`")
    m.add_argument("--output", "-o", required=True, help="where to write RESULT.json")
    m.add_argument("--csv", default=None, help="also write one row per person per frame to this CSV")
    m.add_argument("--motion", default="mog2", choices=["mog2", "knn", "diff", "running-average", "none"],
                   help="background subtraction (default mog2)")
    m.add_argument("--method", default=None, choices=["rule", "metric"],
                   help="rule = the paper's Cf(distance) x pixel height; metric = camera model (default when CAL.json has a camera)")
    m.add_argument("--rule", default=None, help="function rule for --method rule (default: the calibration's choice)")
    m.add_argument("--detector-every", type=int, default=None,
                   help="run the person detector every N frames, tracking in between (default: 1, or 2 for wide "
                        "frames that it sees in tiles)")
    m.add_argument("--paper", action="store_true",
                   help="paper-like configuration: detector on every full frame, background subtraction at full size")
    m.add_argument("--motion-scale", type=_positive_float, default=None,
                   help="background subtraction on frames shrunk to this share (0.5: half size, 1: full size; "
                        "default: half for frames wider than 960 px)")
    m.add_argument("--annotated", default=None, help="write an annotated video (boxes, ids, heights) here")
    m.add_argument("--quiet", "-q", action="store_true", help="no progress bar")

    mp = sub.add_parser("measure-points", help="heights from hand-marked head/foot points")
    mp.add_argument("points", help="POINTS.csv: person,frame,head_x,head_y,foot_x,foot_y")
    mp.add_argument("--calibration", "-c", required=True)
    mp.add_argument("--output", "-o", required=True)

    lv = sub.add_parser("live", help="measure from a camera, file or RTSP/HTTP stream, one JSON line per update")
    lv.add_argument("source", help="camera index, file path or URL")
    lv.add_argument("--calibration", "-c", required=True)
    lv.add_argument("--show", action="store_true", help="show a window with boxes and heights")
    lv.add_argument("--motion", default="mog2", choices=["mog2", "knn", "diff", "running-average", "none"])

    s = sub.add_parser("serve", help="run the web app")
    s.add_argument("--host", default="127.0.0.1")
    s.add_argument("--port", type=int, default=8000)
    s.add_argument("--data", default=None, help="data directory (default: the user's data directory)")
    s.add_argument("--max-upload-mb", type=_positive_float, default=500.0)
    s.add_argument("--workers", type=int, default=2)

    mo = sub.add_parser("models", help="manage the model weights cache")
    mo.add_argument("action", choices=["fetch", "path"])

    d = sub.add_parser("demo", help="render a calibration and a people video, calibrate, measure, compare with the truth")
    d.add_argument("--out", default="demo-out", help="folder for the demo's videos and results")
    d.add_argument("--quiet", "-q", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _dispatch(args)
    except UserError as err:
        print(f"stature: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stature: interrupted", file=sys.stderr)
        return 130


def _dispatch(args) -> int:
    cmd = args.command
    if cmd == "calibrate":
        from .cli_calibrate import cmd_calibrate
        return cmd_calibrate(args)
    if cmd == "measure":
        from .cli_measure import cmd_measure
        return cmd_measure(args)
    if cmd == "measure-points":
        from .cli_points import cmd_measure_points
        return cmd_measure_points(args)
    if cmd == "live":
        from .live import cmd_live
        return cmd_live(args)
    if cmd == "serve":
        from .web.app import cmd_serve
        return cmd_serve(args)
    if cmd == "models":
        from . import models
        paths = models.fetch_models(quiet=False) if args.action == "fetch" else models.model_paths(fetch=False)
        for name, path in paths.items():
            print(f"{name}\t{path}")
        return 0
    if cmd == "demo":
        from .demo import run_demo
        return run_demo(args.out, quiet=args.quiet)
    raise AssertionError(cmd)


if __name__ == "__main__":
    sys.exit(main())
