"""The viewer's local web server: the page, its static files, and the run (a log, a live run or a
campaign's episodes) as JSON.

:class:`ViewerServer` binds ``127.0.0.1`` only, on a free port unless one is given, and answers
exactly these paths, whatever else a request names (no path from a URL ever reaches the file
system, so there is nothing to traverse):

- ``/``: the page (``static/index.html``);
- ``/static/app.js``, ``/static/style.css``: its script and style, from the installed package;
- ``/frames/NAME``: a camera frame recorded beside the log (``run --frames``), only a name
  found in that folder when the server started that matches the frames' pattern, read with a
  bound of :data:`MAX_FRAME_BYTES`;
- ``/api/run``: the run log given on the command line, read once with the run-log reader's
  bounds (:func:`bt_assembly.runlog.numbered_records`), as ``{"header", "ticks", "end",
  "problem", "file"}`` (``problem``: where a broken log breaks off, :func:`load_run`); for a
  live run (:class:`LiveRun`, ``run --view``) the records so far, and with ``?since=K`` only
  the ticks from the K-th on (the page polls it and follows the newest); for a campaign's
  folder its episodes (``{"campaign"}``), and with ``?episode=SEED`` that episode's run log
  (``logs/seed_SEED.jsonl``, the name built from the digits alone);
- ``POST /api/next?token=T``: with ``run --view --step``, the next tick (the one request that
  changes anything, so it carries the run's token).

A request from an address that is not a loopback address is refused (403) before it is read;
every other path is 404. The server is a standard-library ``ThreadingHTTPServer`` in a daemon
thread: nothing to install, nothing served from a CDN, so the page works offline.
"""

from __future__ import annotations

import ipaddress
import json
import math
import queue
import secrets
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any

from ..campaign import SUMMARY_FILE, episode_log
from ..campaign_records import EPISODES_FILE
from ..errors import UsageError
from ..files import MAX_CAMPAIGN_RECORDS_BYTES, FileRefused, read_bounded
from ..runlog import FRAME_PATTERN, frames_folder, numbered_records

#: The largest camera frame served (a 640 x 480 PNG is under 1 MB).
MAX_FRAME_BYTES = 8 * 1024 * 1024
#: The static files the page loads, by URL path: (package file, content type).
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/static/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/static/style.css": ("style.css", "text/css; charset=utf-8"),
}


def recorded_frames(log: str | Path) -> dict[str, Path]:
    """The camera frames recorded beside ``log`` (``run --frames``): file name -> path, only
    regular files whose names match :data:`~bt_assembly.runlog.FRAME_PATTERN`."""
    folder = frames_folder(log)
    if not folder.is_dir():
        return {}
    return {p.name: p for p in sorted(folder.iterdir())
            if FRAME_PATTERN.match(p.name) and p.is_file() and not p.is_symlink()}


def load_run(path: str | Path) -> dict[str, Any]:
    """A run log as the page reads it: the header, the tick records in order, the end record,
    and ``problem``: None, or why the log breaks off after its header (a torn or corrupt line,
    the reader's one-line message naming the file and line), the records before it kept, so
    that the page shows what a crashed run wrote.

    Raises:
        UsageError: what the run-log reader raises for a file that is not a run log (no
            header first), cannot be read or is too large.
    """
    header: dict[str, Any] = {}
    ticks: list[dict[str, Any]] = []
    end: dict[str, Any] | None = None
    problem: str | None = None
    records = numbered_records(path)
    while True:
        try:
            _, record = next(records)
        except StopIteration:
            break
        except FileRefused:
            raise
        except UsageError as error:
            if not header:
                raise
            problem = str(error)
            break
        kind = record.get("type")
        if kind == "header":
            header = record
        elif kind == "tick":
            ticks.append(record)
        elif kind == "end":
            end = record
    frames: dict[int, dict[str, str]] = {}
    for name in recorded_frames(path):
        tick, camera = FRAME_PATTERN.match(name).groups()
        frames.setdefault(int(tick), {})[camera] = name
    return {"file": str(path), "header": header, "ticks": ticks, "end": end,
            "problem": problem, "frames": [[tick, frames[tick]] for tick in sorted(frames)]}


def load_campaign(folder: str | Path) -> dict[str, Any]:
    """A campaign's folder as its page reads it: the campaign header, every episode record
    (with ``has_log``: whether ``eval --logs`` wrote its run log) and the summary.

    Raises:
        UsageError: the folder holds no ``episodes.jsonl`` or it cannot be read.
    """
    folder = Path(folder)
    path = folder / EPISODES_FILE
    if not path.is_file():
        raise UsageError(f"{folder}: not a run log and not a campaign folder (no "
                         f"{EPISODES_FILE}: bt-assembly eval --out {folder} writes one)")
    lines = read_bounded(path, MAX_CAMPAIGN_RECORDS_BYTES, "campaign records").splitlines()
    header: Any = None
    episodes = []
    for number, line in enumerate(lines, start=1):
        try:
            record = json.loads(line)
        except ValueError:
            continue  # a torn line: the campaign itself quarantines it when it runs again
        if number == 1:
            header = record
        elif isinstance(record, dict) and isinstance(record.get("seed"), int):
            record["has_log"] = episode_log(folder, record["seed"]).is_file()
            episodes.append(record)
    summary_path = folder / SUMMARY_FILE
    summary = json.loads(read_bounded(summary_path, MAX_CAMPAIGN_RECORDS_BYTES, "summary")) \
        if summary_path.is_file() else None
    return {"folder": str(folder), "header": header, "episodes": episodes, "summary": summary}


def strict_json(value: Any) -> Any:
    """``value`` with each non-finite float as its text (``"NaN"``, ``"Infinity"``,
    ``"-Infinity"``): a run log may hold them (Python's JSON writes NaN), a browser's
    ``JSON.parse`` refuses them."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if value != value else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, dict):
        return {key: strict_json(item) for key, item in value.items()}
    if isinstance(value, list):
        return [strict_json(item) for item in value]
    return value


def _dumps(value: Any) -> str:
    """Strict JSON of one record: at C speed, unless it holds a non-finite float."""
    try:
        return json.dumps(value, separators=(",", ":"), allow_nan=False)
    except ValueError:
        return json.dumps(strict_json(value), separators=(",", ":"), allow_nan=False)


def _payload(fields: dict[str, Any], ticks: list[str]) -> bytes:
    """An ``/api/run`` body: ``fields`` and ``"ticks"``, the tick records already in strict
    JSON (a live run keeps them so, and a log's are encoded one by one)."""
    parts = [f"{json.dumps(key)}:{_dumps(value)}" for key, value in fields.items()]
    return ("{" + ",".join([*parts, f'"ticks":[{",".join(ticks)}]']) + "}").encode()


def run_payload(run: dict[str, Any]) -> bytes:
    """The ``/api/run`` body: :func:`load_run`'s result as strict JSON, record by record."""
    return _payload({key: run.get(key, []) for key in ("file", "header", "frames", "end",
                                                        "problem")},
                    [_dumps(record) for record in run["ticks"]])


def _static(name: str) -> bytes:
    return resources.files("bt_assembly.viewer").joinpath("static", name).read_bytes()


def is_loopback(address: str) -> bool:
    """Whether ``address`` (an IPv4 or IPv6 text) is a loopback address."""
    try:
        return ipaddress.ip_address(address.split("%", 1)[0]).is_loopback
    except ValueError:
        return False


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:
        pass  # the console belongs to the command, not to every request

    def _send(self, status: HTTPStatus, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def do_POST(self) -> None:
        """``/api/next?token=T``: the next tick of a ``run --view --step`` run."""
        if not is_loopback(self.client_address[0]):
            self._send(HTTPStatus.FORBIDDEN, b"local connections only\n", "text/plain")
            return
        path, _, query = self.path.partition("?")
        live = self.server.live
        if path != "/api/next" or live is None or live.answers is None:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
        elif not secrets.compare_digest(query, f"token={live.token}"):
            self._send(HTTPStatus.FORBIDDEN, b"wrong token\n", "text/plain")
        else:
            live.answers.put("")
            self._send(HTTPStatus.NO_CONTENT, b"", "text/plain")

    def do_GET(self) -> None:
        if not is_loopback(self.client_address[0]):
            self._send(HTTPStatus.FORBIDDEN, b"local connections only\n", "text/plain")
            return
        path, _, query = self.path.partition("?")
        if path in STATIC:
            name, content_type = STATIC[path]
            self._send(HTTPStatus.OK, _static(name), content_type)
        elif path == "/api/run" and self.server.live is not None:
            since = query[len("since="):] if query.startswith("since=") else "0"
            self._send(HTTPStatus.OK, self.server.live.payload(int(since) if since.isdigit()
                                                               and len(since) < 10 else 0),
                       "application/json")
        elif path == "/api/run" and query.startswith("episode="):
            self._send(*self.server.episode(query[len("episode="):]))
        elif path == "/api/run":
            self._send(HTTPStatus.OK, self.server.run_json, "application/json")
        elif path.startswith("/frames/") and path[len("/frames/"):] in self.server.frames:
            frame = self.server.frames[path[len("/frames/"):]]
            try:
                self._send(HTTPStatus.OK, read_bounded(frame, MAX_FRAME_BYTES, "frame"),
                           "image/png")
            except UsageError:  # replaced, grown or gone since the server started
                self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
        elif path == "/favicon.ico":
            self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    run_json: bytes = b"{}"
    live: LiveRun | None = None
    campaign: Path | None = None
    frames: dict[str, Path] = {}  # noqa: RUF012 (set per instance in ViewerServer)

    def episode(self, seed: str) -> tuple[HTTPStatus, bytes, str]:
        """A campaign episode's run log, by its seed (digits only: the file name is built
        here, never taken from the request)."""
        if self.campaign is None or not seed.isdigit() or len(seed) > 12:
            return HTTPStatus.NOT_FOUND, b"not found\n", "text/plain"
        path = episode_log(self.campaign, int(seed))
        try:
            body = run_payload(load_run(path))
        except UsageError as error:
            body = json.dumps({"error": str(error)}).encode()
            return HTTPStatus.NOT_FOUND, body, "application/json"
        return HTTPStatus.OK, body, "application/json"

    def verify_request(self, request: Any, client_address: Any) -> bool:
        return is_loopback(str(client_address[0]))


class LiveRun:
    """A tick observer that keeps the run's records for the page while the run goes on (add it
    to the runner's observers and give it to :class:`ViewerServer` as ``live``).

    Args:
        answers: with ``run --view --step``, the queue the stepper waits on: the page's "next
            tick" button puts an empty answer in it (a POST of ``/api/next`` carrying this
            run's token, which only the page's own ``/api/run`` shows: another site's page
            cannot send it).
    """

    def __init__(self, answers: queue.Queue[str] | None = None) -> None:
        self.answers = answers
        self.token = secrets.token_urlsafe(16)
        self._lock = threading.Lock()
        self.header: dict[str, Any] = {}
        self.ticks: list[str] = []  # each tick record, already strict JSON
        self.end: dict[str, Any] | None = None

    def on_start(self, header: dict[str, Any]) -> None:
        with self._lock:
            self.header, self.ticks, self.end = header, [], None

    def on_tick(self, record: dict[str, Any]) -> None:
        text = _dumps(record)
        with self._lock:
            self.ticks.append(text)

    def on_end(self, summary: dict[str, Any]) -> None:
        with self._lock:
            self.end = summary

    def payload(self, since: int = 0) -> bytes:
        """The ``/api/run`` body: the header, the ticks from ``since`` on, the end record (null
        while the run goes on) and ``live: true``."""
        with self._lock:
            ticks, header, end = self.ticks[max(0, since):], self.header, self.end
        return _payload({"file": "(live)", "live": True, "since": max(0, since),
                         "step_token": self.token if self.answers is not None else None,
                         "header": header, "end": end}, ticks)


class ViewerServer:
    """Serve one run log's page on ``host:port`` (``port`` 0: a free one).

    Args:
        log: the run log file, or a campaign's folder (its page lists the episodes and
            opens the logs ``eval --logs`` wrote), or None with ``live``.
        host: the address to bind: a loopback address only.
        port: the port, 0 for a free one.
        live: a run going on, instead of a log.

    Raises:
        UsageError: for a file that is not a run log.
        ValueError: for a host that is not a loopback address.
    """

    def __init__(self, log: str | Path | None = None, host: str = "127.0.0.1", port: int = 0,
                 *, live: LiveRun | None = None):
        if not is_loopback(host):
            raise ValueError(f"the viewer serves this machine only; {host!r} is not a "
                             f"loopback address")
        if (log is None) == (live is None):
            raise ValueError("give a run log or a live run, one of the two")
        #: the run as served: ``{"file", "header", "ticks", "end"}`` (``end`` None: cut off);
        #: None for a live run
        folder = log is not None and Path(log).is_dir()
        self.run = load_run(log) if log is not None and not folder else None
        self._server = _Server((host, port), _Handler)
        self._server.live = live
        if self.run is not None:
            self._server.run_json = run_payload(self.run)
            self._server.frames = {name: frames_folder(log) / name
                                   for _, cameras in self.run["frames"]
                                   for name in cameras.values()}
        if folder:
            self._server.campaign = Path(log)
            self._server.run_json = _dumps({"campaign": load_campaign(log)}).encode()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}/"

    def serve(self) -> None:
        """Serve in this thread until interrupted (Ctrl-C), then close."""
        try:
            self._server.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            self._server.server_close()

    def wait(self) -> None:
        """Block until interrupted (Ctrl-C) while the server thread serves, then stop it."""
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def start(self) -> ViewerServer:
        """Serve in a daemon thread; returns self."""
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True,
                                        name="bt-assembly-viewer")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._server.shutdown()
        self._server.server_close()

    def __enter__(self) -> ViewerServer:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
