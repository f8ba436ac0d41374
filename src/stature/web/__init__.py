"""The web app (`stature serve`): a Flask service over the same library calls as the CLI.

- :mod:`.store` — the SQLite index of jobs (status, parameters, results) under the data folder.
- :mod:`.jobs` — background worker processes, one per job, with progress, cancel and crash recovery.
- :mod:`.work` — what a worker process runs: calibrate or measure, then the files for the pages.
- :mod:`.forms` — validating form values and uploaded videos before a job starts.
- :mod:`.charts` — chart points from a calibration or a result (pure functions).
- :mod:`.api`, :mod:`.pages` — the JSON API and the server-rendered pages; :mod:`.openapi` documents the API.
- :mod:`.app` — ``create_app(...)`` and ``cmd_serve(args)``.
"""
