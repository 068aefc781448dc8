"""The hf:// provider against a fake Hub on loopback (tests/hub_server.py), driven by huggingface_hub itself.

Evidence is independent of the code under test: the embedded ``mini`` release's own fingerprint,
bytes we published, and the fake Hub's request log.
"""

from __future__ import annotations

import errno
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orbit_builder.sources.hub import (
    HubRef,
    _translate,
    _work_dir,
    download_hub_file,
    fetch_release,
    parse_hf_url,
)
from orbit_dataset.errors import (
    ChecksumMismatchError,
    CorruptSourceError,
    DiskFullError,
    InvalidInputError,
    NetworkError,
    RateLimitedError,
    ReleaseNotFoundError,
    SourcePrivateError,
    SourceRemovedError,
)
from orbit_dataset.release.io import load_release, write_release
from tests.support.hub_server import FakeHub

REPO = "org/orbit-meta"


@pytest.fixture(autouse=True)
def _hermetic(monkeypatch, tmp_path):
    """No offline flag, token or endpoint from the environment; nothing written under ~."""
    for var in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "HF_TOKEN", "HUGGING_FACE_HUB_TOKEN"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))


@pytest.fixture(scope="module")
def mini_files(tmp_path_factory) -> dict:
    folder = write_release(load_release("mini"), tmp_path_factory.mktemp("rel") / "mini")
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def mini_fingerprint() -> str:
    return load_release("mini").fingerprint()


@pytest.fixture
def hub():
    with FakeHub() as server:
        yield server


@pytest.fixture
def cache(tmp_path) -> Path:
    return tmp_path / "hub-cache"


def _video_bytes(n=300_000, seed=7) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


# -- parse_hf_url ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("url, expected", [
    ("hf://org/orbit-meta", HubRef("org/orbit-meta", "dataset", None, "")),
    ("hf://org/orbit-meta@v1.0", HubRef("org/orbit-meta", "dataset", "v1.0", "")),
    ("hf://org/orbit-meta@" + "a" * 40 + "/releases/mini",
     HubRef("org/orbit-meta", "dataset", "a" * 40, "releases/mini")),
    ("hf://datasets/org/videos@main/clips/a.mp4", HubRef("org/videos", "dataset", "main", "clips/a.mp4")),
    ("hf://models/org/m/weights.bin", HubRef("org/m", "model", None, "weights.bin")),
    ("hf://spaces/org/s@refs%2Fpr%2F3/app.py", HubRef("org/s", "space", "refs/pr/3", "app.py")),
    ("hf://datasets/datasets/x_y-z.1/f@g.mp4", HubRef("datasets/x_y-z.1", "dataset", None, "f@g.mp4")),
])
def test_parse_good_forms(url, expected):
    ref = parse_hf_url(url)
    assert ref == expected
    assert parse_hf_url(ref.url()) == ref  # the canonical form parses back to the same reference


@pytest.mark.parametrize("url", [
    "https://huggingface.co/org/repo", "hf:/org/repo", "hf://org", "hf://datasets/org", "hf://org//repo",
    "hf://org/repo/", "hf://org/repo/a//b.mp4", "hf://org/repo/../../etc/passwd", "hf://org/repo/./a.mp4",
    "hf://org/repo@", "hf://org/repo@v1;rm", "hf://org/repo@..", "hf://org/repo@a%2F..%2Fb", "hf://-org/repo",
    "hf://org/re..po", "hf://org/re--po", "hf://org/repo/a b.mp4", "hf://org/repo/a.mp4?x=1",
    "hf://org/repo/a.mp4#t", "hf://org/repo\\a.mp4", "hf://org/" + "r" * 97, None, 42,
])
def test_parse_bad_forms(url):
    with pytest.raises(InvalidInputError) as err:
        parse_hf_url(url)
    assert "hf://OWNER/REPO[@REV][/PATH]" in str(err.value) and repr(url) in str(err.value)


# -- releases ----------------------------------------------------------------------------------------------
def test_pinned_release_reads_back_as_mini(hub, cache, mini_files, mini_fingerprint):
    video = _video_bytes()
    sha1 = hub.commit(REPO, {**mini_files, "videos/big.mp4": video, "notes/other.parquet": b"x" * 100})
    rel = fetch_release(f"hf://{REPO}@{sha1}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert rel.commit_sha == sha1 and rel.pinned and rel.revision == sha1 and rel.repo_id == REPO
    assert not rel.from_cache
    assert load_release(rel.folder).fingerprint() == mini_fingerprint
    assert {p.name for p in rel.folder.iterdir()} == set(mini_files)
    paths = [p for _, p, _ in hub.requests]
    assert not any("big.mp4" in p or "other.parquet" in p for p in paths)  # only the release's files
    assert not any("/revision/" in p for p in paths)  # a full sha is used as is, never resolved


def test_second_commit_pinned_keeps_old_unpinned_follows_main(hub, cache, mini_files):
    sha1 = hub.commit(REPO, mini_files)
    sha2 = hub.commit(REPO, {**mini_files, "SUMMARY.md": b"# changed summary\n"})
    assert sha1 != sha2
    old = fetch_release(f"hf://{REPO}@{sha1}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    new = fetch_release(f"hf://{REPO}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert (old.folder / "SUMMARY.md").read_bytes() == mini_files["SUMMARY.md"]
    assert (new.folder / "SUMMARY.md").read_bytes() == b"# changed summary\n"
    assert (old.commit_sha, old.pinned) == (sha1, True)
    assert (new.commit_sha, new.pinned, new.revision) == (sha2, False, None)
    assert new.pinned_url == f"hf://{REPO}@{sha2}" and old.pinned_url == f"hf://{REPO}@{sha1}"
    # a tag resolves through the Hub but is not a pin (it can move): the commit sha is
    hub.tag(REPO, "v1.0", sha1)
    tagged = fetch_release(f"hf://datasets/{REPO}@v1.0", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert (tagged.commit_sha, tagged.pinned, tagged.revision) == (sha1, False, "v1.0")
    assert tagged.pinned_url == f"hf://{REPO}@{sha1}"


def test_subfolder_release(hub, cache, mini_files, mini_fingerprint):
    files = {f"releases/mini/{k}": v for k, v in mini_files.items()}
    files["release.json"] = b'{"decoy": true}'  # a root file that must not be fetched
    sha = hub.commit(REPO, files)
    rel = fetch_release(f"hf://{REPO}@{sha}/releases/mini", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert rel.folder.parts[-2:] == ("releases", "mini") and rel.commit_sha == sha
    assert load_release(rel.folder).fingerprint() == mini_fingerprint
    assert not (rel.folder.parent.parent / "release.json").exists()
    assert rel.pinned_url == f"hf://{REPO}@{sha}/releases/mini"
    by_file = fetch_release(f"hf://{REPO}@{sha}/releases/mini/release.json", cache_dir=cache, endpoint=hub.endpoint,
                            token=False)  # naming the release.json itself means its folder
    assert by_file.folder == rel.folder
    with pytest.raises(ReleaseNotFoundError) as err:  # a folder without release.json
        fetch_release(f"hf://{REPO}@{sha}/releases", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert err.value.field == "path" and "releases" in str(err.value)


def test_offline_after_fetch_uses_cache_without_requests(hub, cache, mini_files, mini_fingerprint, monkeypatch):
    sha = hub.commit(REPO, mini_files)
    online_pinned = fetch_release(f"hf://{REPO}@{sha}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    online_head = fetch_release(f"hf://{REPO}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    before = len(hub.requests)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    pinned = fetch_release(f"hf://{REPO}@{sha}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    head = fetch_release(f"hf://{REPO}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert len(hub.requests) == before  # nothing reached the server
    assert pinned.folder == online_pinned.folder and head.folder == online_head.folder
    assert (pinned.commit_sha, pinned.pinned, pinned.from_cache) == (sha, True, True)
    assert (head.commit_sha, head.pinned, head.from_cache) == (sha, False, True)  # refs/main: unpinned
    assert load_release(head.folder).fingerprint() == mini_fingerprint


def test_offline_with_empty_cache(hub, cache, mini_files, monkeypatch):
    sha = hub.commit(REPO, mini_files)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    for ref in (f"hf://{REPO}@{sha}", f"hf://{REPO}"):
        with pytest.raises(NetworkError) as err:
            fetch_release(ref, cache_dir=cache, endpoint=hub.endpoint, token=False)
        assert "HF_HUB_OFFLINE" in str(err.value) and REPO in str(err.value) and str(cache) in str(err.value)
    with pytest.raises(NetworkError, match="HF_HUB_OFFLINE"):
        download_hub_file(f"hf://{REPO}@{sha}/release.json", cache / "x.json", endpoint=hub.endpoint, token=False)
    assert hub.requests == []


def test_missing_repo_revision_and_gated(hub, cache, mini_files):
    sha = hub.commit(REPO, mini_files)
    with pytest.raises(ReleaseNotFoundError) as err:
        fetch_release("hf://org/nope", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert err.value.field == "repo" and err.value.value == "org/nope" and "Repository Not Found" in str(err.value)
    with pytest.raises(ReleaseNotFoundError) as err:
        fetch_release(f"hf://{REPO}@no-such-branch", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert err.value.field == "revision" and "no-such-branch" in str(err.value)
    with pytest.raises(ReleaseNotFoundError):  # a sha the repo never had
        fetch_release(f"hf://{REPO}@{'0' * 40}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    hub.gate(REPO)
    with pytest.raises(SourcePrivateError) as err:
        fetch_release(f"hf://{REPO}@{sha}", cache_dir=cache / "g", endpoint=hub.endpoint, token=False)
    assert "huggingface-cli login" in str(err.value) and "restricted" in str(err.value)
    with pytest.raises(SourcePrivateError) as err:  # with a token that has no access: 403
        download_hub_file(f"hf://{REPO}@{sha}/SUMMARY.md", cache / "s.md", endpoint=hub.endpoint, token="hf_abc")
    assert err.value.status == "private" and "not in the authorized list" in str(err.value)
    assert any(h.get("authorization") == "Bearer hf_abc" for _, p, h in hub.requests if "/resolve/" in p)


@pytest.mark.parametrize("status, cls", [(429, RateLimitedError), (500, NetworkError), (503, NetworkError)])
def test_hub_http_errors(hub, cache, mini_files, status, cls):
    hub.commit(REPO, mini_files)
    hub.inject("/revision/", status)
    with pytest.raises(cls) as err:
        fetch_release(f"hf://{REPO}", cache_dir=cache, endpoint=hub.endpoint, token=False)
    assert str(status) in str(err.value)
    assert not isinstance(err.value, ReleaseNotFoundError)


def test_unreachable_hub(cache):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(NetworkError) as err:
        fetch_release(f"hf://{REPO}", cache_dir=cache, endpoint=f"http://127.0.0.1:{port}", token=False)
    assert "ConnectError" in str(err.value) and err.value.status == "unreachable"


def test_unreachable_hub_download(tmp_path, monkeypatch):
    import time as real_time

    import huggingface_hub.utils._http as hf_http

    class _NoSleep:  # huggingface_hub backs off ~20 s before giving up; skip the waiting, keep the retries
        def __getattr__(self, name):
            return getattr(real_time, name)

        @staticmethod
        def sleep(seconds):
            pass

    monkeypatch.setattr(hf_http, "time", _NoSleep())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(NetworkError) as err:
        download_hub_file(f"hf://{REPO}/a.mp4", tmp_path / "a.mp4", endpoint=f"http://127.0.0.1:{port}",
                          token=False, source_id="src-a")
    assert err.value.status == "unreachable" and err.value.source_id == "src-a"
    assert os.listdir(tmp_path) == []


# -- source files ------------------------------------------------------------------------------------------
def test_download_is_byte_identical_and_atomic(hub, tmp_path):
    video = _video_bytes()
    sha = hub.commit("org/videos", {"clips/a.mp4": video, "clips/b.mp4": b"other"})
    dest = tmp_path / "sources" / "a.mp4"
    seen = []

    def progress(done, total):
        seen.append((done, total, dest.exists()))

    out = download_hub_file(f"hf://datasets/org/videos@{sha}/clips/a.mp4", dest, endpoint=hub.endpoint,
                            token=False, progress=progress, source_id="src-a")
    assert out == dest and dest.read_bytes() == video
    assert os.listdir(dest.parent) == ["a.mp4"]  # no work folder, no Hub cache left behind
    assert seen and seen[-1][:2] == (len(video), len(video))
    assert all(not existed for _, _, existed in seen)  # never visible at its name while downloading
    assert [d for d, _, _ in seen] == sorted(d for d, _, _ in seen)


def test_concurrent_downloads_of_one_file(hub, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    video = _video_bytes(seed=11)
    sha = hub.commit("org/videos", {"a.mp4": video})
    dest = tmp_path / "a.mp4"
    with ThreadPoolExecutor(3) as pool:
        outs = list(pool.map(lambda _: download_hub_file(f"hf://org/videos@{sha}/a.mp4", dest,
                                                         endpoint=hub.endpoint, token=False), range(3)))
    assert outs == [dest] * 3 and dest.read_bytes() == video and os.listdir(tmp_path) == ["a.mp4"]


def test_model_repo_and_small_file(hub, tmp_path):
    sha = hub.commit("org/m", {"weights.bin": b"w" * 1000, "notes.txt": b"hello"}, repo_type="model")
    assert download_hub_file("hf://models/org/m/weights.bin", tmp_path / "w.bin", endpoint=hub.endpoint,
                             token=False).read_bytes() == b"w" * 1000
    assert download_hub_file(f"hf://models/org/m@{sha}/notes.txt", tmp_path / "n.txt", endpoint=hub.endpoint,
                             token=False).read_bytes() == b"hello"
    assert any(p.startswith("/org/m/resolve/") for _, p, _ in hub.requests)


def test_missing_file_leaves_existing_dest_untouched(hub, tmp_path):
    sha = hub.commit("org/videos", {"clips/a.mp4": b"a" * 10})
    dest = tmp_path / "a.mp4"
    dest.write_bytes(b"previous build")
    with pytest.raises(SourceRemovedError) as err:
        download_hub_file(f"hf://org/videos@{sha}/clips/gone.mp4", dest, endpoint=hub.endpoint, token=False,
                          source_id="src-gone")
    assert err.value.status == "removed" and err.value.source_id == "src-gone"
    assert "clips/gone.mp4" in str(err.value) and "Entry Not Found" in str(err.value)
    with pytest.raises(SourceRemovedError):
        download_hub_file("hf://org/novideos/a.mp4", dest, endpoint=hub.endpoint, token=False)
    assert dest.read_bytes() == b"previous build" and os.listdir(tmp_path) == ["a.mp4"]
    with pytest.raises(InvalidInputError):  # a repo, not a file
        download_hub_file("hf://org/videos", dest, endpoint=hub.endpoint, token=False)


def test_dropped_connection_is_resumed_with_range(hub, tmp_path):
    from huggingface_hub import constants

    chunk = constants.DOWNLOAD_CHUNK_SIZE  # huggingface_hub writes (and can resume from) whole chunks
    video = _video_bytes(chunk + 200_000, seed=3)
    sha = hub.commit("org/videos", {"a.mp4": video})
    hub.drop("/cdn/", after=chunk + 50_000)
    dest = download_hub_file(f"hf://org/videos@{sha}/a.mp4", tmp_path / "a.mp4", endpoint=hub.endpoint, token=False)
    assert dest.read_bytes() == video
    ranges = [h.get("range") for m, p, h in hub.requests if m == "GET" and p.startswith("/cdn/")]
    assert ranges == [None, f"bytes={chunk}-"]


def test_wrong_bytes_and_checksums(hub, tmp_path):
    import hashlib

    video = _video_bytes(seed=5)
    sha = hub.commit("org/videos", {"a.mp4": video})
    url = f"hf://org/videos@{sha}/a.mp4"
    good = hashlib.sha256(video).hexdigest()
    with pytest.raises(ChecksumMismatchError) as err:
        download_hub_file(url, tmp_path / "a.mp4", endpoint=hub.endpoint, token=False, sha256="0" * 64)
    assert good in str(err.value) and not (tmp_path / "a.mp4").exists()
    assert download_hub_file(url, tmp_path / "a.mp4", endpoint=hub.endpoint, token=False,
                             sha256=good.upper()).read_bytes() == video
    hub.corrupt("/cdn/")
    with pytest.raises(CorruptSourceError) as err:
        download_hub_file(url, tmp_path / "b.mp4", endpoint=hub.endpoint, token=False)
    assert good in str(err.value) and err.value.status == "corrupt"
    assert sorted(os.listdir(tmp_path)) == ["a.mp4"]


def test_leftovers_of_a_killed_download_are_removed(hub, tmp_path):
    sha = hub.commit("org/videos", {"a.mp4": b"v" * 5000})
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    host = _work_dir(tmp_path / "a.mp4").name.split("-")[1]
    stale = tmp_path / f".a.mp4.hub-{host}-{int(dead.stdout)}-0a1b2c3d"
    (stale / "blobs").mkdir(parents=True)
    (stale / "blobs" / "x.incomplete").write_bytes(b"partial")
    alive = tmp_path / f".a.mp4.hub-{host}-{os.getppid()}-0a1b2c3d"  # a live process's folder is left alone
    other_host = tmp_path / f".a.mp4.hub-elsewhere-{int(dead.stdout)}-0a1b2c3d"  # so is one of another host
    alive.mkdir()
    other_host.mkdir()
    download_hub_file(f"hf://org/videos@{sha}/a.mp4", tmp_path / "a.mp4", endpoint=hub.endpoint, token=False)
    assert sorted(os.listdir(tmp_path)) == sorted(["a.mp4", alive.name, other_host.name])


def test_kill_9_during_download_then_a_fresh_download(hub, tmp_path):
    import signal
    import time

    video = _video_bytes(2_000_000, seed=13)
    sha = hub.commit("org/videos", {"a.mp4": video})
    hub.throttle("/cdn/", 200_000)  # 10 s for the whole file: the kill lands mid-download
    dest = tmp_path / "a.mp4"
    code = ("import sys; from orbit_builder.sources.hub import download_hub_file; "
            "download_hub_file(sys.argv[1], sys.argv[2], endpoint=sys.argv[3], token=False)")
    proc = subprocess.Popen([sys.executable, "-c", code, f"hf://org/videos@{sha}/a.mp4", str(dest), hub.endpoint])
    try:
        deadline = time.monotonic() + 30
        while not (hub.count("/cdn/") and any(tmp_path.rglob("*.incomplete"))):
            assert time.monotonic() < deadline and proc.poll() is None, "the download never started"
            time.sleep(0.05)
        time.sleep(0.5)  # ~100 kB in flight
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not dest.exists() and [p.name.startswith(".a.mp4.hub-") for p in tmp_path.iterdir()] == [True]
    hub.throttle("/cdn/", None)
    assert download_hub_file(f"hf://org/videos@{sha}/a.mp4", dest, endpoint=hub.endpoint,
                             token=False).read_bytes() == video
    assert os.listdir(tmp_path) == ["a.mp4"]  # the dead process's partial download is gone


def test_disk_full_and_os_errors_map_to_disk_full():
    ref = parse_hf_url("hf://org/videos/a.mp4")
    err = _translate(OSError(errno.ENOSPC, "No space left on device"), what="source 'a'", ref=ref, release=False,
                     offline=False, cache_dir=None, source_id="a")
    assert isinstance(err, DiskFullError) and err.source_id == "a" and "No space left" in str(err)
    assert _translate(ValueError("unrelated"), what="x", ref=ref, release=False, offline=False, cache_dir=None,
                      source_id=None) is None
