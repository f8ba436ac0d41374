"""`stature measure VIDEO --calibration CAL.json --output RESULT.json [...]`: the body of the command."""

from __future__ import annotations

import sys

from .calibration import load_calibration
from .errors import UserError
from .files import write_json_atomic
from .pipeline import MeasureOptions, measure_video
from .result import format_table


def cmd_measure(args) -> int:
    calibration = load_calibration(args.calibration)
    every = getattr(args, "detector_every", None)
    if every is not None and every < 1:
        raise UserError(f"--detector-every must be at least 1, got {every}")
    options = MeasureOptions(motion=args.motion, method=args.method, rule=args.rule,
                             detector_every=1 if getattr(args, "paper", False) else (every or 1))
    result = measure_video(args.video, calibration, options, csv_path=args.csv,
                           annotated_path=args.annotated, quiet=args.quiet)
    write_json_atomic(args.output, result)
    print(format_table(result))
    if not args.quiet:
        t = result["timing_ms"]
        stages = ", ".join(f"{k} {v:.1f}" for k, v in t.items() if k not in ("total", "bootstrap_total"))
        print(f"per frame: {t['total']:.1f} ms ({stages}); background bootstrap {t['bootstrap_total']:.0f} ms",
              file=sys.stderr)
    return 0
