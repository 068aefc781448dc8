"""The direct HTTP(S) provider (`orbit_builder.sources.http`) against loopback servers with injected faults.

Every expectation comes from outside the code under test: the bytes and SHA-256 of the body the
server holds (hashlib), the requests the server recorded, the file system, and the fake `sleep`
that records each backoff delay instead of waiting.
"""

from __future__ import annotations

import errno
import hashlib
import os
import random
import re
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import textwrap
import time
from collections import namedtuple
from pathlib import Path

import pytest

from orbit_builder.sources import http as fetch_http
from orbit_builder.sources.http import HttpOptions, check_url, download_http
from orbit_dataset.errors import (
    ChecksumMismatchError,
    DiskFullError,
    DownloadTimeoutError,
    GeoBlockedError,
    InvalidInputError,
    NetworkError,
    RateLimitedError,
    SchemeNotAllowedError,
    SourceMismatchError,
    SourcePrivateError,
    SourceRemovedError,
    SourceUnavailableError,
)
from tests.support.loopback import LoopbackServer, _Handler
from tests.support.paths import REPO

BODY = random.Random(7).randbytes(300_000)
SHA = hashlib.sha256(BODY).hexdigest()
FAST = HttpOptions(connect_timeout=2.0, read_timeout=2.0, retries=3)


class FakeSleep:
    """Records the delays asked for instead of sleeping."""

    def __init__(self):
        self.calls: list[float] = []

    def __call__(self, seconds: float) -> None:
        self.calls.append(seconds)


def header(headers: dict, name: str):
    return next((v for k, v in headers.items() if k.lower() == name.lower()), None)


def leftovers(dest: Path) -> list[str]:
    return sorted(p.name for p in dest.parent.iterdir())


@pytest.fixture
def srv():
    with LoopbackServer() as server:
        yield server


@pytest.fixture
def fake_sleep():
    return FakeSleep()


# --- the happy path -------------------------------------------------------------------------------------------

def test_full_download_with_checksum_and_progress(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY)
    calls = []
    dest = tmp_path / "v.mp4"
    out = download_http(srv.url("/v.mp4"), dest, sha256=SHA.upper(), expected_size=len(BODY), options=FAST,
                        progress=lambda done, total: calls.append((done, total)), sleep=fake_sleep)
    assert out == dest and dest.read_bytes() == BODY
    assert leftovers(dest) == ["v.mp4"]  # no .part, no sidecar
    assert calls[-1] == (len(BODY), len(BODY))
    assert fake_sleep.calls == []
    get = srv.gets("/v.mp4")
    assert len(get) == 1 and header(get[0], "Range") is None
    assert header(get[0], "User-Agent").startswith("orbit-dataset/")


def test_existing_dest_is_returned_untouched(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY)
    dest = tmp_path / "v.mp4"
    dest.write_bytes(b"already here")
    assert download_http(srv.url("/v.mp4"), dest, sleep=fake_sleep) == dest
    assert dest.read_bytes() == b"already here" and srv.requests == []


def test_dest_never_holds_a_partial_file_while_streaming(srv, tmp_path, fake_sleep):
    srv.add("/slow.mp4", BODY, rate=1_000_000)  # ~0.3 s
    dest = tmp_path / "slow.mp4"
    seen = []

    def progress(done, total):
        seen.append((done, dest.exists(), (tmp_path / "slow.mp4.part").exists()))

    download_http(srv.url("/slow.mp4"), dest, options=HttpOptions(progress_every=16384), progress=progress,
                  sleep=fake_sleep)
    during = seen[:-1]
    assert len(during) >= 5
    assert all(not at_dest and at_part for _, at_dest, at_part in during)
    assert dest.read_bytes() == BODY


# --- resume ---------------------------------------------------------------------------------------------------

def test_mid_stream_drop_resumes_with_range(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    first, second = srv.gets("/v.mp4")
    assert header(first, "Range") is None
    assert header(second, "Range") == "bytes=100000-"
    assert header(second, "If-Range") == '"' + SHA[:16] + '"'  # the loopback server's ETag
    assert fake_sleep.calls == [FAST.backoff]
    assert leftovers(dest) == ["v.mp4"]


def test_server_ignoring_range_restarts_from_zero(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, drop_after=[120_000], ranges=False)
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(srv.gets("/v.mp4")[1], "Range") == "bytes=120000-"


def test_part_from_a_previous_run_is_resumed(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "v.mp4"
    with pytest.raises(NetworkError) as info:  # no retries: the "previous run" ends with a part on disk
        download_http(srv.url("/v.mp4"), dest, options=HttpOptions(retries=0), source_id="s1", sleep=fake_sleep)
    assert info.value.status == "unreachable" and info.value.source_id == "s1"
    assert srv.url("/v.mp4") in str(info.value)
    part = tmp_path / "v.mp4.part"
    assert part.read_bytes() == BODY[:100_000] and not dest.exists()
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(srv.gets("/v.mp4")[-1], "Range") == "bytes=100000-"


def test_complete_part_killed_before_rename_is_finalised_from_416(srv, tmp_path, fake_sleep, monkeypatch):
    srv.add("/v.mp4", BODY)
    dest = tmp_path / "v.mp4"
    real_replace = os.replace

    def killed_at_rename(src, dst):
        if str(src).endswith(".part"):
            raise KeyboardInterrupt("killed")
        return real_replace(src, dst)

    monkeypatch.setattr(fetch_http.os, "replace", killed_at_rename)
    with pytest.raises(KeyboardInterrupt):
        download_http(srv.url("/v.mp4"), dest, options=FAST, sleep=fake_sleep)
    monkeypatch.setattr(fetch_http.os, "replace", real_replace)
    assert (tmp_path / "v.mp4.part").stat().st_size == len(BODY)
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(srv.gets("/v.mp4")[-1], "Range") == f"bytes={len(BODY)}-"  # answered 416 */total


def test_file_changed_on_server_restarts(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "v.mp4"
    with pytest.raises(NetworkError):
        download_http(srv.url("/v.mp4"), dest, options=HttpOptions(retries=0), sleep=fake_sleep)
    shorter = BODY[::-1][:60_000]  # now smaller than the part: 416, stale
    srv.add("/v.mp4", shorter)
    download_http(srv.url("/v.mp4"), dest, sha256=hashlib.sha256(shorter).hexdigest(), options=FAST,
                  sleep=fake_sleep)
    assert dest.read_bytes() == shorter
    dest.unlink()
    srv.add("/w.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "w.mp4"
    with pytest.raises(NetworkError):
        download_http(srv.url("/w.mp4"), dest, options=HttpOptions(retries=0), sleep=fake_sleep)
    longer = BODY[::-1] + b"x" * 1000  # 206 with another total: the part belongs to another version
    srv.add("/w.mp4", longer)
    download_http(srv.url("/w.mp4"), dest, sha256=hashlib.sha256(longer).hexdigest(), options=FAST,
                  sleep=fake_sleep)
    assert dest.read_bytes() == longer
    assert fake_sleep.calls == []  # stale parts are refetched at once


def test_kill_9_during_download_then_resume(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, rate=150_000)  # 2 s in full
    dest = tmp_path / "v.mp4"
    script = textwrap.dedent(f"""
        from orbit_builder.sources.http import download_http
        download_http({srv.url('/v.mp4')!r}, {str(dest)!r})
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO)
    part = tmp_path / "v.mp4.part"
    deadline = time.monotonic() + 20
    while not (part.exists() and part.stat().st_size >= 60_000) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL and not dest.exists()
    kept = part.stat().st_size
    assert 60_000 <= kept < len(BODY) and part.read_bytes() == BODY[:kept]
    srv.routes["/v.mp4"].rate = None
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(srv.gets("/v.mp4")[-1], "Range") == f"bytes={kept}-"


# --- retries and the status mapping ---------------------------------------------------------------------------

def test_500_then_200(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, statuses=[500, 502, 503])
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert fake_sleep.calls == [1.0, 2.0, 4.0]  # exponential backoff
    assert len(srv.gets("/v.mp4")) == 4


def test_503_retry_after_is_honoured_and_capped(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, statuses=[(503, {"Retry-After": "7"}), (503, {"Retry-After": "3600"}),
                                      (503, {"Retry-After": "Wed, 21 Oct 2015 07:28:00 GMT"})])
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, options=HttpOptions(max_backoff=60.0), sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert fake_sleep.calls == [7.0, 60.0, 0.0]  # seconds; capped at max_backoff; a date in the past


def test_5xx_forever_is_a_network_error(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, statuses=[500] * 10)
    with pytest.raises(NetworkError) as info:
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", options=HttpOptions(retries=2, max_backoff=1.5),
                      sleep=fake_sleep)
    assert info.value.status == "unreachable" and "HTTP 500" in str(info.value) and "error 500" in str(info.value)
    assert fake_sleep.calls == [1.0, 1.5] and len(srv.gets("/v.mp4")) == 3
    assert leftovers(tmp_path / "v.mp4") == []


def test_429_forever_is_rate_limited(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, statuses=[(429, {"Retry-After": "2"})] * 10)
    with pytest.raises(RateLimitedError) as info:
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", options=FAST, source_id="yt1", sleep=fake_sleep)
    assert info.value.status == "rate-limited" and info.value.source_id == "yt1"
    assert "429" in str(info.value) and srv.url("/v.mp4") in str(info.value)
    assert fake_sleep.calls == [2.0] * FAST.retries and len(srv.gets("/v.mp4")) == FAST.retries + 1


@pytest.mark.parametrize("code, cls, status", [
    (404, SourceRemovedError, "removed"), (410, SourceRemovedError, "removed"),
    (403, SourcePrivateError, "private"), (401, SourcePrivateError, "private"),
    (451, GeoBlockedError, "geo-blocked"), (400, SourceUnavailableError, "unavailable"),
])
def test_final_statuses_are_not_retried(srv, tmp_path, fake_sleep, code, cls, status):
    srv.add("/v.mp4", BODY, statuses=[code] * 3)
    with pytest.raises(cls) as info:
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", options=FAST, source_id="s9", sleep=fake_sleep)
    assert type(info.value) is cls and info.value.status == status and info.value.source_id == "s9"
    assert f"HTTP {code}" in str(info.value) and f"error {code}" in str(info.value)  # the server's own text
    assert srv.url("/v.mp4") in str(info.value) and "--source-dir" in str(info.value)
    assert fake_sleep.calls == [] and len(srv.gets("/v.mp4")) == 1
    assert leftovers(tmp_path / "v.mp4") == []


def test_unregistered_path_is_removed(srv, tmp_path, fake_sleep):
    with pytest.raises(SourceRemovedError):
        download_http(srv.url("/gone.mp4"), tmp_path / "gone.mp4", sleep=fake_sleep)


class StallEveryGet(_Handler):
    """Stalls every GET (the stock loopback route stalls only the first one)."""

    def _send_body(self, route, data, drop, stall):
        return super()._send_body(route, data, drop, stall=True)


def test_stall_forever_is_a_timeout(srv, tmp_path, fake_sleep):
    srv._httpd.RequestHandlerClass = StallEveryGet
    srv.add("/v.mp4", BODY, stall_after=0, stall_seconds=1.5)
    opts = HttpOptions(read_timeout=0.3, retries=2)
    t0 = time.monotonic()
    with pytest.raises(DownloadTimeoutError) as info:
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", options=opts, sleep=fake_sleep)
    assert time.monotonic() - t0 < 4.4  # three 0.3 s stalls, not three of the server's 1.5 s
    assert info.value.status == "timeout" and "ReadTimeout" in str(info.value)
    assert len(srv.gets("/v.mp4")) == 3 and fake_sleep.calls == [1.0, 2.0]


def test_one_stall_is_retried_and_resumed(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, stall_after=80_000, stall_seconds=1.0)
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=HttpOptions(read_timeout=0.3), sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    m = re.fullmatch(r"bytes=(\d+)-", header(srv.gets("/v.mp4")[1], "Range"))
    assert m and 0 < int(m.group(1)) <= 80_000 + 16384


def test_progress_resets_the_failure_count(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY, drop_after=[70_000] * 4)  # five GETs, each drop after real progress
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=HttpOptions(retries=1), sleep=fake_sleep)
    assert dest.read_bytes() == BODY and fake_sleep.calls == [1.0] * 4
    srv.add("/w.mp4", BODY, drop_after=[0, 0, 0])  # no progress: the budget runs out
    with pytest.raises(NetworkError):
        download_http(srv.url("/w.mp4"), tmp_path / "w.mp4", options=HttpOptions(retries=1), sleep=fake_sleep)
    assert len(srv.gets("/w.mp4")) == 2


def test_refetching_the_same_bytes_is_not_progress(srv, tmp_path, fake_sleep):
    """A server that ignores Range and drops at the same place each time must not loop for ever."""
    srv.add("/v.mp4", BODY, drop_after=[70_000] * 5, ranges=False)  # the 6th GET would succeed
    with pytest.raises(NetworkError, match="connection"):
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", options=HttpOptions(retries=2), sleep=fake_sleep)
    assert len(srv.gets("/v.mp4")) == 3 and fake_sleep.calls == [1.0, 2.0]


@pytest.mark.parametrize("bad", [{"read_timeout": 0}, {"connect_timeout": -1.0}, {"retries": -1}])
def test_options_are_checked(bad):
    with pytest.raises(InvalidInputError, match=next(iter(bad))):
        HttpOptions(**bad)


def test_connection_refused_is_a_network_error(tmp_path, fake_sleep):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(NetworkError) as info:
        download_http(f"http://127.0.0.1:{port}/v.mp4", tmp_path / "v.mp4", options=FAST, sleep=fake_sleep)
    assert type(info.value) is NetworkError and "ConnectError" in str(info.value)
    assert len(fake_sleep.calls) == FAST.retries


# --- integrity ------------------------------------------------------------------------------------------------

def test_wrong_bytes_are_a_checksum_mismatch(srv, tmp_path, fake_sleep):
    wrong = bytearray(BODY)
    wrong[1234] ^= 0xFF
    srv.add("/v.mp4", bytes(wrong))
    dest = tmp_path / "v.mp4"
    with pytest.raises(ChecksumMismatchError) as info:
        download_http(srv.url("/v.mp4"), dest, sha256=SHA, source_id="s2", sleep=fake_sleep)
    assert info.value.status == "checksum-mismatch" and info.value.source_id == "s2"
    assert SHA in str(info.value) and hashlib.sha256(wrong).hexdigest() in str(info.value)
    assert leftovers(dest) == []


def test_size_differing_from_the_release_is_refused_before_download(srv, tmp_path, fake_sleep):
    srv.add("/v.mp4", BODY)
    with pytest.raises(SourceMismatchError) as info:
        download_http(srv.url("/v.mp4"), tmp_path / "v.mp4", expected_size=len(BODY) + 1, sleep=fake_sleep)
    assert str(len(BODY)) in str(info.value) and str(len(BODY) + 1) in str(info.value)
    assert leftovers(tmp_path / "v.mp4") == []


# --- URL safety -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("url, cls", [
    ("ftp://127.0.0.1/v.mp4", SchemeNotAllowedError), ("file:///etc/passwd", SchemeNotAllowedError),
    ("synthetic://x", SchemeNotAllowedError), ("https:///nohost", SchemeNotAllowedError),
    ("-o/tmp/x https://h/v", InvalidInputError), ("--exec=sh", InvalidInputError),
    ("https://h/a b.mp4", InvalidInputError), ("https://h/a\nb", InvalidInputError),
    ("https://h/a\x00", InvalidInputError), ("http://example.com/v.mp4", SchemeNotAllowedError),
])
def test_bad_urls_are_refused(url, cls, tmp_path, fake_sleep):
    with pytest.raises(cls) as info:
        download_http(url, tmp_path / "v.mp4", sleep=fake_sleep)
    assert repr(url) in str(info.value)
    assert leftovers(tmp_path / "v.mp4") == []


def test_plain_http_to_a_non_loopback_host_makes_no_connection(srv, tmp_path, fake_sleep, monkeypatch):
    srv.add("/v.mp4", BODY)
    url = f"http://127.1:{srv.port}/v.mp4"  # resolves to this very server, but the host is not allowed
    connects = []
    monkeypatch.setattr(socket.socket, "connect", lambda self, addr: connects.append(addr))
    with pytest.raises(SchemeNotAllowedError) as info:
        download_http(url, tmp_path / "v.mp4", sleep=fake_sleep)
    assert "https://" in str(info.value) and info.value.status == "not-allowed"
    assert connects == [] and srv.requests == []
    assert check_url("https://example.com/v.mp4") == "https://example.com/v.mp4"
    assert check_url(url, HttpOptions(plain_http_hosts=("127.1",))) == url


def test_redirects_followed_but_never_to_another_scheme(srv, tmp_path, fake_sleep):
    srv.add("/real.mp4", BODY)
    srv.add("/moved.mp4", b"", statuses=[(302, {"Location": "/real.mp4"})])
    dest = tmp_path / "v.mp4"
    download_http(srv.url("/moved.mp4"), dest, sha256=SHA, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    for target in ("file:///etc/passwd", "ftp://127.0.0.1/x", "http://example.com/real.mp4"):
        srv.add("/evil.mp4", b"", statuses=[(302, {"Location": target})])
        with pytest.raises(SchemeNotAllowedError) as info:
            download_http(srv.url("/evil.mp4"), tmp_path / "e.mp4", sleep=fake_sleep)
        assert target in str(info.value)
    srv.add("/odd.mp4", b"", statuses=[(302, {"Location": "/a b.mp4"})])
    with pytest.raises(SourceUnavailableError, match="malformed") as info:
        download_http(srv.url("/odd.mp4"), tmp_path / "o.mp4", sleep=fake_sleep)
    assert info.value.status == "unavailable"
    srv.add("/loop.mp4", b"", statuses=[(301, {"Location": "/loop.mp4"})] * 20)
    with pytest.raises(SourceUnavailableError, match="redirects"):
        download_http(srv.url("/loop.mp4"), tmp_path / "l.mp4", options=HttpOptions(max_redirects=3),
                      sleep=fake_sleep)
    assert len(srv.gets("/loop.mp4")) == 4
    assert leftovers(dest) == ["v.mp4"]


# --- TLS ------------------------------------------------------------------------------------------------------

@pytest.fixture
def tls_srv(tmp_path):
    import trustme
    ca = trustme.CA()
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    ca.issue_cert("127.0.0.1").configure_cert(ctx)
    server = LoopbackServer()
    server._httpd.socket = ctx.wrap_socket(server._httpd.socket, server_side=True)
    server._httpd.handle_error = lambda request, address: None  # the refused handshakes are expected
    pem = tmp_path / "ca.pem"
    ca.cert_pem.write_to_path(str(pem))
    with server:
        yield server, f"https://127.0.0.1:{server.port}", str(pem)


def test_https_self_signed_needs_the_ca_bundle(tls_srv, tmp_path, fake_sleep):
    server, base, pem = tls_srv
    server.add("/v.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "v.mp4"
    with pytest.raises(NetworkError) as info:
        download_http(base + "/v.mp4", dest, options=FAST, sleep=fake_sleep)
    assert "ca_bundle" in str(info.value) and "CERTIFICATE_VERIFY_FAILED" in str(info.value)
    assert fake_sleep.calls == [] and server.requests == [] and not dest.exists()
    download_http(base + "/v.mp4", dest, sha256=SHA, options=HttpOptions(ca_bundle=pem), sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(server.gets("/v.mp4")[-1], "Range") == "bytes=100000-"  # resume works over TLS too
    with pytest.raises(InvalidInputError, match="ca_bundle"):
        download_http(base + "/v.mp4", tmp_path / "w.mp4", options=HttpOptions(ca_bundle=str(tmp_path / "no.pem")))


def test_https_to_http_redirect_is_refused(tls_srv, srv, tmp_path, fake_sleep):
    server, base, pem = tls_srv
    srv.add("/v.mp4", BODY)
    server.add("/v.mp4", b"", statuses=[(302, {"Location": srv.url("/v.mp4")})])
    with pytest.raises(SchemeNotAllowedError, match="https -> http"):
        download_http(base + "/v.mp4", tmp_path / "v.mp4", options=HttpOptions(ca_bundle=pem), sleep=fake_sleep)
    assert srv.requests == [] and len(server.gets("/v.mp4")) == 1


# --- disk -----------------------------------------------------------------------------------------------------

class FullDisk:
    """A part file that takes ``budget`` bytes, then fails like a full disk (a partial last write)."""

    def __init__(self, fh, budget):
        self.fh, self.budget = fh, budget

    def write(self, data):
        if self.budget <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        n = self.fh.write(bytes(data[:self.budget]))
        self.budget -= n
        return n

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()


def test_enospc_while_writing_keeps_the_part_for_resume(srv, tmp_path, fake_sleep, monkeypatch):
    srv.add("/v.mp4", BODY)
    dest = tmp_path / "v.mp4"
    real_open = fetch_http._open_part
    monkeypatch.setattr(fetch_http, "_open_part", lambda path, mode: FullDisk(real_open(path, mode), 123_457))
    with pytest.raises(DiskFullError) as info:
        download_http(srv.url("/v.mp4"), dest, options=FAST, source_id="s3", sleep=fake_sleep)
    assert info.value.status == "disk-full" and info.value.source_id == "s3"
    assert "--cache-dir" in str(info.value) and "No space left" in str(info.value)
    assert fake_sleep.calls == [] and not dest.exists()
    assert (tmp_path / "v.mp4.part").read_bytes() == BODY[:123_457]
    monkeypatch.setattr(fetch_http, "_open_part", real_open)
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY
    assert header(srv.gets("/v.mp4")[-1], "Range") == "bytes=123457-"


def test_real_file_size_limit_is_disk_full(srv, tmp_path, fake_sleep):
    """A real EFBIG from the kernel (RLIMIT_FSIZE in a child process), not a patched write."""
    srv.add("/v.mp4", BODY)
    dest = tmp_path / "v.mp4"
    script = textwrap.dedent(f"""
        import resource, signal, sys
        from orbit_builder.sources.http import download_http
        from orbit_dataset.errors import DiskFullError
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))
        try:
            download_http({srv.url('/v.mp4')!r}, {str(dest)!r})
        except DiskFullError as exc:
            print(exc.status, exc)
            sys.exit(3)
    """)
    res = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert res.returncode == 3, res.stderr
    assert res.stdout.startswith("disk-full")
    part = tmp_path / "v.mp4.part"
    assert part.read_bytes() == BODY[:100_000] and not dest.exists()
    download_http(srv.url("/v.mp4"), dest, sha256=SHA, options=FAST, sleep=fake_sleep)
    assert dest.read_bytes() == BODY


def test_disk_space_is_checked_before_any_byte(srv, tmp_path, fake_sleep, monkeypatch):
    srv.add("/v.mp4", BODY, drop_after=[100_000])
    dest = tmp_path / "v.mp4"
    with pytest.raises(NetworkError):
        download_http(srv.url("/v.mp4"), dest, options=HttpOptions(retries=0), sleep=fake_sleep)
    part = tmp_path / "v.mp4.part"
    before = (part.read_bytes(), part.stat().st_mtime_ns)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 5000, 5000))
    with pytest.raises(DiskFullError) as info:
        download_http(srv.url("/v.mp4"), dest, source_id="s4", sleep=fake_sleep)
    msg = str(info.value)
    assert str(len(BODY) - 100_000) in msg and "5000 bytes free" in msg and "--cache-dir" in msg
    assert (part.read_bytes(), part.stat().st_mtime_ns) == before and not dest.exists()
    fresh = tmp_path / "fresh.mp4"
    with pytest.raises(DiskFullError):
        download_http(srv.url("/v.mp4"), fresh, sleep=fake_sleep)
    assert not fresh.exists() and not (tmp_path / "fresh.mp4.part").exists()

