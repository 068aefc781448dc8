"""An HTTP server on 127.0.0.1 for the network tests, with faults injected per route.

    with LoopbackServer() as srv:
        srv.add("/v.mp4", data, drop_after=[50_000], statuses=[500])
        url = srv.url("/v.mp4")
        ...
        srv.requests  # [(method, path, headers dict), ...] as received

A route serves ``body`` (bytes) with ``Content-Length``, ``ETag`` and byte ranges
(``Range: bytes=N-`` / ``N-M`` -> 206). Faults, consumed in request order:

* ``statuses``: answer the first requests with these codes (e.g. ``[500, 503]``), then the body;
  a ``(code, headers)`` pair adds headers (``Retry-After``);
* ``drop_after``: for the k-th successful GET, close the connection after that many body bytes
  (one entry per GET; ``None`` entries serve in full);
* ``stall_after``: after that many body bytes, sleep ``stall_seconds`` before going on (once);
* ``rate``: bytes per second (throttled in 16 KiB writes) — for kill-during-download tests;
* ``ranges=False``: ignore Range headers (answer 200 with the whole body);
* ``content_type``, ``headers``: extra response headers (HTML pages for yt-dlp's generic extractor).

``route.sent`` counts the body bytes written to clients (a transfer the client stopped early).

A route's ``body`` may be a callable ``(handler) -> bytes`` (to build pages naming the server's URL).
"""

from __future__ import annotations

import hashlib
import socket
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable


@dataclass
class Route:
    body: bytes | Callable
    content_type: str = "video/mp4"
    statuses: list = field(default_factory=list)
    drop_after: list = field(default_factory=list)
    stall_after: int | None = None
    stall_seconds: float = 0.0
    rate: float | None = None
    ranges: bool = True
    headers: dict = field(default_factory=dict)
    gets: int = 0
    sent: int = 0  # body bytes written to clients, all requests together
    lock: threading.Lock = field(default_factory=threading.Lock)


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    server_version = "orbit-loopback/1"

    def log_message(self, *args):  # quiet
        pass

    def _route(self) -> Route | None:
        path = self.path.split("?", 1)[0]
        self.server.owner.requests.append((self.command, self.path, dict(self.headers.items())))
        return self.server.owner.routes.get(path)

    def do_HEAD(self):
        self._serve(head=True)

    def do_GET(self):
        self._serve(head=False)

    def _serve(self, head: bool):
        route = self._route()
        if route is None:
            return self._plain(404, b"not found")
        with route.lock:
            status = route.statuses.pop(0) if route.statuses else None
        if status is not None:
            code, extra = status if isinstance(status, tuple) else (status, {})
            return self._plain(code, f"error {code}".encode(), extra)
        body = route.body(self) if callable(route.body) else route.body
        total = len(body)
        start, end = 0, total - 1
        rng = self.headers.get("Range")
        code = 200
        if rng and route.ranges and rng.startswith("bytes="):
            a, _, b = rng[6:].partition("-")
            start = int(a) if a else 0
            end = min(int(b), total - 1) if b else total - 1
            if start >= total:
                return self._plain(416, b"range not satisfiable", {"Content-Range": f"bytes */{total}"})
            code = 206
        self.send_response(code)
        self.send_header("Content-Type", route.content_type)
        self.send_header("Content-Length", str(end - start + 1))
        self.send_header("Accept-Ranges", "bytes" if route.ranges else "none")
        self.send_header("ETag", '"' + hashlib.sha256(body).hexdigest()[:16] + '"')
        if code == 206:
            self.send_header("Content-Range", f"bytes {start}-{end}/{total}")
        for k, v in route.headers.items():
            self.send_header(k, v)
        self.end_headers()
        if head:
            return
        with route.lock:
            k = route.gets
            route.gets += 1
        drop = route.drop_after[k] if k < len(route.drop_after) else None
        self._send_body(route, body[start:end + 1], drop, stall=(k == 0))

    def _send_body(self, route: Route, data: bytes, drop: int | None, stall: bool):
        sent, step = 0, 16384
        try:
            while sent < len(data):
                limit = len(data) if drop is None else drop
                if sent >= limit:
                    self._drop()
                    return
                if stall and route.stall_after is not None and sent >= route.stall_after:
                    time.sleep(route.stall_seconds)
                    stall = False
                n = min(step, len(data) - sent, limit - sent)
                self.wfile.write(data[sent:sent + n])
                self.wfile.flush()
                sent += n
                with route.lock:
                    route.sent += n
                if route.rate:
                    time.sleep(n / route.rate)
            if drop is not None and drop <= sent:
                self._drop()
        except (BrokenPipeError, ConnectionResetError):
            pass

    def _drop(self):
        self.close_connection = True
        try:
            self.connection.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def _plain(self, code: int, text: bytes, headers: dict | None = None):
        self.send_response(code)
        self.send_header("Content-Type", "text/plain")
        self.send_header("Content-Length", str(len(text)))
        for k, v in (headers or {}).items():
            self.send_header(k, str(v))
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(text)


class LoopbackServer:
    """A threaded HTTP server on an ephemeral loopback port (context manager)."""

    def __init__(self):
        self.routes: dict[str, Route] = {}
        self.requests: list[tuple[str, str, dict]] = []
        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
        self._httpd.daemon_threads = True
        self._httpd.owner = self
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="loopback-http", daemon=True)

    @property
    def port(self) -> int:
        return self._httpd.server_address[1]

    def url(self, path: str) -> str:
        return f"http://127.0.0.1:{self.port}{path}"

    def add(self, path: str, body, **faults) -> Route:
        route = Route(body, **faults)
        self.routes[path] = route
        return route

    def gets(self, path: str) -> list[dict]:
        """Headers of every GET received for ``path``."""
        return [h for m, p, h in self.requests if m == "GET" and p.split("?", 1)[0] == path]

    def __enter__(self) -> "LoopbackServer":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
