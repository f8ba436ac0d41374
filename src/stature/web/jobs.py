"""Background jobs: one worker process per job (``python -m stature.web.work JOB_DIR``), at most
``workers`` at once, the rest queued in the index. A process per job isolates jobs from each other
and from the server (a crash fails one job) and makes cancelling a plain ``terminate``.

A scheduler thread starts queued jobs; one thread per running job reads its progress lines and
records the outcome. At start-up, jobs the index still calls ``running`` (the server was killed)
are marked failed with a reason; queued jobs are started as usual.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

from .charts import job_summary
from .store import INTERRUPTED, Store

CANCELLED = "cancelled by the user"


class JobRunner:
    def __init__(self, store: Store, workers: int = 2, worker_command: list[str] | None = None):
        self.store = store
        self.workers = max(1, int(workers))
        self.worker_command = worker_command or [sys.executable, "-m", "stature.web.work"]
        self._procs: dict[str, subprocess.Popen] = {}
        self._cancelled: set[str] = set()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
        self._scheduler: threading.Thread | None = None

    # ----------------------------------------------------------------- control
    def start(self) -> None:
        self.store.recover()
        self._scheduler = threading.Thread(target=self._schedule, name="stature-scheduler", daemon=True)
        self._scheduler.start()

    def wake(self) -> None:
        self._wake.set()

    def cancel(self, job_id: str) -> bool:
        """Cancel a queued or running job; False when it had already finished."""
        with self._lock:
            proc = self._procs.get(job_id)
            if proc is None:
                return self.store.finish(job_id, "cancelled", error=CANCELLED)
            self._cancelled.add(job_id)
        proc.terminate()
        return True

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the scheduler; running jobs are ended and marked failed (interrupted)."""
        self._stopping.set()
        self._wake.set()
        with self._lock:
            procs = list(self._procs.values())
        for proc in procs:
            proc.terminate()
        for thread in list(self._threads) + ([self._scheduler] if self._scheduler else []):
            thread.join(timeout)

    def running(self) -> int:
        with self._lock:
            return len(self._procs)

    def _env(self) -> dict:
        """Share the cores between the jobs that may run at once (numeric libraries' thread pools)."""
        threads = str(max(1, (os.cpu_count() or 1) // self.workers))
        env = dict(os.environ)
        for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "STATURE_THREADS"):
            env.setdefault(name, threads)
        return env

    # ----------------------------------------------------------------- scheduling
    def _schedule(self) -> None:
        while not self._stopping.is_set():
            if self.running() < self.workers:
                job = self.store.next_queued()
                if job is not None:
                    try:
                        self._launch(job)
                    except Exception as err:  # a broken job folder must not stop the scheduler
                        self.store.finish(job["id"], "failed", error=f"could not start the job: {err}")
                    continue
            self._wake.wait(1.0)
            self._wake.clear()

    def _launch(self, job: dict) -> None:
        job_id = job["id"]
        job_dir = self.store.job_dir(job_id)
        spec = {"kind": job["kind"], "params": job["params"], "input": input_path(job_dir),
                "calibration": (self.store.job_file(job["calibration_id"], "calibration.json")
                                if job.get("calibration_id") else None)}
        with open(os.path.join(job_dir, "job.json"), "w", encoding="utf-8") as f:
            json.dump(spec, f)
        with self._lock:  # so that a cancel sees either a queued job or its process
            if not self.store.start(job_id):
                return
            try:
                with open(os.path.join(job_dir, "worker.log"), "ab") as log:
                    proc = subprocess.Popen(self.worker_command + [job_dir], stdout=subprocess.PIPE, stderr=log,
                                            stdin=subprocess.DEVNULL, text=True, bufsize=1, env=self._env())
            except OSError as err:
                self.store.finish(job_id, "failed", error=f"could not start a worker process: {err}")
                return
            self._procs[job_id] = proc
        thread = threading.Thread(target=self._watch, args=(job, proc), name=f"stature-job-{job_id}", daemon=True)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()

    def _watch(self, job: dict, proc: subprocess.Popen) -> None:
        job_id = job["id"]
        outcome: dict = {}
        try:
            for line in proc.stdout:
                try:
                    message = json.loads(line)
                except ValueError:
                    continue
                if "progress" in message:
                    self.store.set_progress(job_id, message["progress"])
                else:
                    outcome = message
        finally:
            proc.wait()
            with self._lock:
                self._procs.pop(job_id, None)
                cancelled = job_id in self._cancelled
                self._cancelled.discard(job_id)
            self._record(job, proc.returncode, outcome, cancelled)
            self._wake.set()

    def _record(self, job: dict, returncode: int, outcome: dict, cancelled: bool) -> None:
        job_id = job["id"]
        if cancelled:
            self.store.finish(job_id, "cancelled", error=CANCELLED)
        elif outcome.get("done"):
            try:
                result = _read_output(self.store.job_dir(job_id), job["kind"])
            except (OSError, ValueError) as err:
                self.store.finish(job_id, "failed", error=f"the worker wrote no readable output: {err}")
            else:
                self.store.finish(job_id, "done", result=result, summary=job_summary(job["kind"], result))
        elif outcome.get("error"):
            self.store.finish(job_id, "failed", error=str(outcome["error"]))
        elif self._stopping.is_set():
            self.store.finish(job_id, "failed", error=INTERRUPTED)
        else:
            self.store.finish(job_id, "failed",
                              error=f"the worker process ended unexpectedly (exit code {returncode})")


def input_path(job_dir: str) -> str:
    names = [n for n in os.listdir(job_dir) if n.startswith("input.")]
    if len(names) != 1:
        raise RuntimeError(f"job folder {job_dir} has no single input file")
    return os.path.join(job_dir, names[0])


def _read_output(job_dir: str, kind: str):
    from .work import CALIBRATION_FILE, RESULT_FILE

    name = CALIBRATION_FILE if kind == "calibration" else RESULT_FILE
    with open(os.path.join(job_dir, name), encoding="utf-8") as f:
        return json.load(f)
