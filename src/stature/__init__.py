"""stature — measure people's height from the video of one static camera.

Library API (the CLI and the web app are thin shells over these):

- :func:`stature.calibration.calibrate_video` — ArUco marker video -> :class:`Calibration`
- :func:`stature.pipeline.measure_video` — people video + calibration -> result dict (RESULT.json)
- :class:`stature.camera.Camera` — the metric camera model (pure geometry)
"""

__version__ = "0.1.0"
