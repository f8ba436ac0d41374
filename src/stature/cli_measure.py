"""`stature measure VIDEO --calibration CAL.json --output RESULT.json [...]`: the body of the command."""

from __future__ import annotations

import sys
from dataclasses import replace

from .calibration import load_calibration
from .errors import UserError
from .files import check_outputs, write_json_atomic
from .pipeline import MeasureOptions, measure_video, paper_like
from .result import check_annotated_path, format_table


def cmd_measure(args) -> int:
    check_outputs({"--output": args.output, "--csv": args.csv, "--annotated": args.annotated},
                  {"the video": args.video, "the calibration": args.calibration})
    if args.annotated:
        check_annotated_path(args.annotated)
    calibration = load_calibration(args.calibration)
    every = getattr(args, "detector_every", None)
    paper = getattr(args, "paper", False)
    if every is not None and every < 1:
        raise UserError(f"--detector-every must be at least 1, got {every}")
    if paper and every not in (None, 1):
        raise UserError("--paper runs the detector on every frame: leave out --detector-every")
    scale = getattr(args, "motion_scale", None)
    if scale is not None and not 0.1 <= scale <= 1.0:
        raise UserError(f"--motion-scale must be between 0.1 and 1, got {scale}")
    if paper and scale not in (None, 1.0):
        raise UserError("--paper subtracts the background at full size: leave out --motion-scale")
    options = MeasureOptions(motion=args.motion, method=args.method, rule=args.rule, motion_scale=scale or 0.0)
    if paper:
        options = paper_like(options)
    elif every is not None:
        options = replace(options, detector_every=every)
    result = measure_video(args.video, calibration, options, csv_path=args.csv,
                           annotated_path=args.annotated, quiet=args.quiet, fps=getattr(args, "fps", None))
    write_json_atomic(args.output, result)
    print(format_table(result))
    if not args.quiet:
        t = result["timing_ms"]
        stages = ", ".join(f"{k} {v:.1f}" for k, v in t.items() if k not in ("total", "bootstrap_total"))
        print(f"per frame: {t['total']:.1f} ms ({stages}); background bootstrap {t['bootstrap_total']:.0f} ms",
              file=sys.stderr)
    return 0
