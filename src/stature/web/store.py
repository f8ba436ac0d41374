"""The data folder and its SQLite index of jobs.

Layout of the data folder::

    index.sqlite3            jobs: id, kind, status, progress, error, params, result, times
    jobs/<id>/input.<ext>    the uploaded video, under a generated name
    jobs/<id>/...            the job's outputs (CAL.json, RESULT.json, CSV, annotated video, frames)
    tmp/                     uploads being received

A job is ``queued`` -> ``running`` -> ``done`` | ``failed`` | ``cancelled``. Only this module writes
the index; every call opens its own connection, so request threads and job threads share it safely.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import secrets
import sqlite3
import threading
from contextlib import contextmanager

KINDS = ("calibration", "measurement")
STATUSES = ("queued", "running", "done", "failed", "cancelled")
FINISHED = ("done", "failed", "cancelled")
JOB_ID = re.compile(r"^[0-9a-f]{16}$")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    error TEXT,
    params TEXT NOT NULL,
    upload_name TEXT,
    calibration_id TEXT,
    result TEXT,
    summary TEXT,
    created TEXT NOT NULL,
    started TEXT,
    finished TEXT
);
CREATE INDEX IF NOT EXISTS jobs_kind_created ON jobs (kind, created);
"""

INTERRUPTED = "interrupted: the server stopped while this job was running; start it again"


def now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def new_job_id() -> str:
    return secrets.token_hex(8)


class Store:
    """The data folder: job folders and the index."""

    def __init__(self, data_dir: str):
        self.root = os.path.abspath(data_dir)
        self.jobs_dir = os.path.join(self.root, "jobs")
        self.tmp_dir = os.path.join(self.root, "tmp")
        for folder in (self.root, self.jobs_dir, self.tmp_dir):
            os.makedirs(folder, exist_ok=True)
        self.db_path = os.path.join(self.root, "index.sqlite3")
        self._lock = threading.Lock()
        with self._connect() as db:
            db.executescript(_SCHEMA)

    @contextmanager
    def _connect(self):
        db = sqlite3.connect(self.db_path, timeout=30)
        db.row_factory = sqlite3.Row
        try:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
            with db:
                yield db
        finally:
            db.close()

    # ----------------------------------------------------------------- folders
    def job_dir(self, job_id: str) -> str:
        if not JOB_ID.match(job_id or ""):
            raise ValueError(f"not a job id: {job_id!r}")
        return os.path.join(self.jobs_dir, job_id)

    def job_file(self, job_id: str, name: str) -> str:
        return os.path.join(self.job_dir(job_id), name)

    # ----------------------------------------------------------------- writing
    def add(self, job_id: str, kind: str, params: dict, upload_name: str | None = None,
            calibration_id: str | None = None) -> None:
        assert kind in KINDS
        with self._lock, self._connect() as db:
            db.execute(
                "INSERT INTO jobs (id, kind, status, progress, params, upload_name, calibration_id, created)"
                " VALUES (?, ?, 'queued', 0, ?, ?, ?, ?)",
                (job_id, kind, json.dumps(params), upload_name, calibration_id, now()))

    def start(self, job_id: str) -> bool:
        """queued -> running; False when the job is no longer queued (cancelled meanwhile)."""
        with self._lock, self._connect() as db:
            cur = db.execute("UPDATE jobs SET status='running', started=?, progress=0 WHERE id=? AND status='queued'",
                             (now(), job_id))
            return cur.rowcount == 1

    def set_progress(self, job_id: str, progress: float) -> None:
        with self._lock, self._connect() as db:
            db.execute("UPDATE jobs SET progress=? WHERE id=? AND status='running'",
                       (max(0.0, min(1.0, float(progress))), job_id))

    def finish(self, job_id: str, status: str, *, result=None, summary=None, error: str | None = None) -> bool:
        """End a queued or running job; False if it had already ended (e.g. cancelled first).
        ``summary`` is the small part of the result that the lists show."""
        assert status in FINISHED
        with self._lock, self._connect() as db:
            cur = db.execute(
                "UPDATE jobs SET status=?, error=?, result=?, summary=?, finished=?,"
                " progress=CASE WHEN ?='done' THEN 1 ELSE progress END"
                " WHERE id=? AND status IN ('queued', 'running')",
                (status, error, _dumps(result), _dumps(summary), now(), status, job_id))
            return cur.rowcount == 1

    def recover(self) -> int:
        """At start-up: jobs left ``running`` by a crash or a stop are marked failed with a reason."""
        with self._lock, self._connect() as db:
            cur = db.execute("UPDATE jobs SET status='failed', error=?, finished=? WHERE status='running'",
                             (INTERRUPTED, now()))
            return cur.rowcount

    # ----------------------------------------------------------------- reading
    def get(self, job_id: str, kind: str | None = None) -> dict | None:
        if not JOB_ID.match(job_id or ""):
            return None
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE id=?", (job_id,)).fetchone()
        job = _job(row) if row else None
        if job is not None and kind is not None and job["kind"] != kind:
            return None
        return job

    def list(self, kind: str, status: str | None = None, limit: int = 200) -> list[dict]:
        """Jobs of one kind, newest first, with their summary but not their full result."""
        columns = "id, kind, status, progress, error, params, upload_name, calibration_id, " \
                  "NULL AS result, summary, created, started, finished"
        sql, args = f"SELECT {columns} FROM jobs WHERE kind=?", [kind]
        if status:
            sql += " AND status=?"
            args.append(status)
        sql += " ORDER BY created DESC, rowid DESC LIMIT ?"
        args.append(int(limit))
        with self._connect() as db:
            return [_job(r) for r in db.execute(sql, args).fetchall()]

    def next_queued(self) -> dict | None:
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE status='queued' ORDER BY created, rowid LIMIT 1").fetchone()
        return _job(row) if row else None


def _dumps(value) -> str | None:
    return json.dumps(value) if value is not None else None


def _job(row: sqlite3.Row) -> dict:
    job = dict(row)
    job["params"] = json.loads(job["params"]) if job.get("params") else {}
    for key in ("result", "summary"):
        job[key] = json.loads(job[key]) if job.get(key) else None
    return job
