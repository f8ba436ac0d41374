"""The web app: ``create_app(...)`` builds the Flask app over a data folder; ``cmd_serve(args)`` is
``stature serve`` (binds 127.0.0.1 unless told otherwise, stops cleanly on Ctrl-C or SIGTERM)."""

from __future__ import annotations

import ipaddress
import logging
import os
import signal
import sys
import tempfile

from flask import Flask, Request, jsonify, render_template, request
from werkzeug.exceptions import HTTPException, RequestEntityTooLarge
from werkzeug.serving import WSGIRequestHandler, make_server

from .. import __version__
from .api import api
from .jobs import JobRunner
from .pages import pages
from .service import Service
from .store import Store

MIB = 1024 * 1024
FORM_OVERHEAD = 64 * 1024  # multipart headers and the small form fields, on top of the file
DRAIN_LIMIT = 2048 * MIB  # read and drop at most this much of a refused upload so the client sees the 413


def default_data_dir() -> str:
    from platformdirs import user_data_dir

    return user_data_dir("stature")


class _Request(Request):
    """Uploads are received into the data folder's tmp/ (an unnamed temporary file)."""

    upload_dir: str = tempfile.gettempdir()

    def _get_file_stream(self, total_content_length, content_type, filename=None, content_length=None):
        return tempfile.TemporaryFile("wb+", dir=self.upload_dir)


def create_app(data_dir: str, *, max_upload_mb: float = 500.0, workers: int = 2, start_jobs: bool = True) -> Flask:
    """The app over ``data_dir`` (created if missing). ``start_jobs`` starts the background
    scheduler (and first marks jobs that a crash left running as failed)."""
    store = Store(data_dir)
    max_bytes = int(max_upload_mb * MIB)
    runner = JobRunner(store, workers=workers)
    here = os.path.dirname(__file__)
    app = Flask("stature.web", template_folder=os.path.join(here, "templates"),
                static_folder=os.path.join(here, "static"), static_url_path="/static")
    app.request_class = type("UploadRequest", (_Request,), {"upload_dir": store.tmp_dir})
    app.config.update(MAX_CONTENT_LENGTH=max_bytes + FORM_OVERHEAD, JSON_SORT_KEYS=False)
    app.json.sort_keys = False
    app.extensions["stature"] = Service(store=store, runner=runner, max_upload_bytes=max_bytes)
    app.register_blueprint(api)
    app.register_blueprint(pages)
    app.jinja_env.globals["version"] = __version__
    _errors(app, max_bytes)

    @app.after_request
    def _headers(response):
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("X-Frame-Options", "DENY")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault("Content-Security-Policy",
                                    "default-src 'self'; img-src 'self' data: blob:; object-src 'none'; "
                                    "frame-ancestors 'none'; base-uri 'none'; form-action 'self'")
        return response

    if start_jobs:
        runner.start()
    return app


def _errors(app: Flask, max_bytes: int) -> None:
    def answer(status: int, message: str):
        if request.path.startswith("/api/") or \
                request.accept_mimetypes.best_match(["text/html", "application/json"]) == "application/json":
            response = jsonify({"error": message})
            response.status_code = status
            return response
        return render_template("error.html", code=status, message=message), status

    @app.errorhandler(RequestEntityTooLarge)
    def _too_large(err):
        _drain_request_body()
        return answer(413, f"the upload is larger than this server's limit of {max_bytes / MIB:g} MB "
                           "(stature serve --max-upload-mb)")

    @app.errorhandler(HTTPException)
    def _http(err: HTTPException):
        return answer(err.code or 500, err.description or err.name)

    @app.errorhandler(Exception)
    def _bug(err: Exception):
        app.logger.exception("unhandled error on %s %s", request.method, request.path)
        return answer(500, f"internal error ({type(err).__name__}); see the server's log")


def _drain_request_body() -> None:
    """Read the rest of a refused request so the client gets the answer instead of a broken pipe."""
    stream = request.environ.get("wsgi.input")
    left = min(request.content_length or 0, DRAIN_LIMIT)
    try:
        while left > 0 and stream is not None:
            chunk = stream.read(min(left, MIB))
            if not chunk:
                break
            left -= len(chunk)
    except OSError:
        pass


class _QuietHandler(WSGIRequestHandler):
    """Log uploads and errors, not every poll of a job's status."""

    def log_request(self, code="-", size="-"):
        status = int(code) if str(code).isdigit() else 0
        if status >= 400 or self.command not in ("GET", "HEAD"):
            super().log_request(code, size)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def cmd_serve(args) -> int:
    from ..errors import UserError

    data_dir = os.path.abspath(os.path.expanduser(args.data or default_data_dir()))
    if args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}")
    if not 0 <= args.port <= 65535:
        raise UserError(f"--port must be between 0 and 65535, got {args.port}")
    try:
        app = create_app(data_dir, max_upload_mb=args.max_upload_mb, workers=args.workers, start_jobs=False)
    except OSError as err:
        raise UserError(f"cannot use the data directory {data_dir}: {err.strerror or err}") from None
    try:
        server = make_server(args.host, args.port, app, threaded=True, request_handler=_QuietHandler)
    except OSError as err:
        raise UserError(f"cannot listen on {args.host}:{args.port}: {err.strerror or err}") from None
    logging.getLogger("werkzeug").setLevel(logging.INFO)
    runner = app.extensions["stature"].runner
    runner.start()
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"stature: serving http://{host}:{server.port}/  (data: {data_dir}; Ctrl-C stops)", flush=True)
    if not _is_loopback(args.host):
        print("stature: warning: listening beyond this machine; there is no login, anyone who can reach "
              "the port can upload and read results", file=sys.stderr, flush=True)

    def _stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _stop)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        print("stature: stopping", file=sys.stderr, flush=True)
        runner.stop()
        server.server_close()
    return 0
