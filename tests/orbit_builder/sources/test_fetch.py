"""orbit_builder.sources: synthetic sources cached by URL, local files, typed errors, fingerprint checks."""

from __future__ import annotations

import dataclasses
import shutil

import pytest

from orbit_builder.sources.cache import synthetic_cache_path
from orbit_builder.sources.fetch import (
    FetchOptions,
    fetch_source,
    find_in_source_dir,
    local_path,
    provider_for,
)
from orbit_dataset.errors import (
    OrbitFileNotFoundError,
    SchemeNotAllowedError,
    SourceMismatchError,
    UnsupportedSourceError,
)
from tests.support.tiny_release import tiny


@pytest.fixture(scope="module")
def source():
    rel, work = tiny()
    return rel.sources["street-a"], work / "cache"


def test_synthetic_source_is_rendered_once_and_cached(source, tmp_path):
    src, _ = source
    path = fetch_source(src, tmp_path)
    assert path == synthetic_cache_path(src, tmp_path) and path.is_file()
    mtime = path.stat().st_mtime_ns
    assert fetch_source(src, tmp_path) == path and path.stat().st_mtime_ns == mtime  # not rendered again
    assert not [p for p in path.parent.iterdir() if ".partial" in p.name]
    other = dataclasses.replace(src, url=src.url.replace("seed=3", "seed=4"))
    assert synthetic_cache_path(other, tmp_path) != path  # keyed by the URL


def test_local_files_and_source_dir(source, tmp_path):
    src, cache = source
    cached = fetch_source(src, cache)
    copy = shutil.copy(cached, tmp_path / "street.mp4")
    for url in (f"file://{copy}", str(copy)):
        assert fetch_source(dataclasses.replace(src, url=url), tmp_path / "c") == copy
    assert local_path("file:///a/b%20c.mp4").as_posix() == "/a/b c.mp4"
    (tmp_path / "dl").mkdir()
    shutil.copy(cached, tmp_path / "dl" / "street-a.mp4")
    web = dataclasses.replace(src, url="https://www.youtube.com/watch?v=abcdefghijk")
    assert fetch_source(web, tmp_path / "c", local_dir=tmp_path / "dl") == tmp_path / "dl" / "street-a.mp4"


def test_unsupported_not_allowed_and_missing(source, tmp_path):
    src, _ = source
    with pytest.raises(UnsupportedSourceError, match="ftp"):
        fetch_source(dataclasses.replace(src, url="ftp://example.org/v.mp4"), tmp_path)
    with pytest.raises(UnsupportedSourceError, match="loopback"):  # plain http to another host
        fetch_source(dataclasses.replace(src, url="http://example.org/v.mp4"), tmp_path)
    only_web = FetchOptions(allowed_kinds=("https", "youtube", "hf"))
    with pytest.raises(SchemeNotAllowedError, match="synthetic") as info:
        fetch_source(src, tmp_path, options=only_web)
    assert info.value.status == "not-allowed" and info.value.source_id == src.id
    with pytest.raises(OrbitFileNotFoundError, match="does not exist"):
        fetch_source(dataclasses.replace(src, url=f"file://{tmp_path}/none.mp4"), tmp_path)


def test_providers_by_url():
    rel, _ = tiny()
    src = rel.sources["street-a"]
    cases = {"https://example.org/a/v.mp4": "http", "https://example.org/v.MKV": "http",
             "https://vimeo.com/123456": "yt-dlp", "https://www.youtube.com/watch?v=abcdefghijk": "yt-dlp",
             "youtube://abcdefghijk": "yt-dlp", "hf://datasets/org/repo/v.mp4": "hub", "file:///a.mp4": "local",
             "/data/a.mp4": "local", "http://127.0.0.1:8000/v.mp4": "http"}
    for url, provider in cases.items():
        assert provider_for(dataclasses.replace(src, url=url)) == provider, url


def test_source_dir_by_id_url_name_or_youtube_id(source, tmp_path):
    src, cache = source
    video = fetch_source(src, cache)
    d = tmp_path / "mine"
    d.mkdir()
    web = dataclasses.replace(src, url="https://example.org/videos/Beach%20Walk.mp4")
    shutil.copy(video, d / "Beach Walk.mp4")  # the URL's own file name
    assert find_in_source_dir(web, d) == d / "Beach Walk.mp4"
    yt = dataclasses.replace(src, url="https://youtu.be/abcdefghijk")
    assert find_in_source_dir(yt, d) is None
    shutil.copy(video, d / "A walk on the beach [abcdefghijk].webm")  # yt-dlp's default name
    assert find_in_source_dir(yt, d) == d / "A walk on the beach [abcdefghijk].webm"
    shutil.copy(video, d / f"{src.id}.mkv")  # the source id wins
    assert find_in_source_dir(yt, d) == d / f"{src.id}.mkv"
    dotted = dataclasses.replace(src, id="other", url="https://example.org/x/..mp4")
    assert find_in_source_dir(dotted, d) is None  # no hidden or dot names from a URL
    with pytest.raises(OrbitFileNotFoundError, match="not a folder"):
        find_in_source_dir(src, tmp_path / "nope")


def test_mismatching_file_is_refused(source, tmp_path):
    src, cache = source
    canal = fetch_source(tiny()[0].sources["canal-b"], cache)
    wrong = dataclasses.replace(src, url=str(canal))  # street-a's fingerprints, canal-b's pixels
    with pytest.raises(SourceMismatchError, match="fingerprint"):
        fetch_source(wrong, tmp_path)
    with pytest.raises(SourceMismatchError, match="SHA-256"):
        fetch_source(dataclasses.replace(src, url=str(canal), sha256="0" * 64), tmp_path)
    assert fetch_source(wrong, tmp_path, verify=False) == canal


def test_a_download_in_use_by_another_build_is_not_deleted(source, tmp_path):
    """discard_source deletes a downloaded source only when no build holds its lease."""
    from orbit_builder.sources.cache import discard_source, download_path
    from orbit_builder.sources.fetch import acquire_source
    from tests.support.loopback import LoopbackServer

    src, cache = source
    data = fetch_source(src, cache).read_bytes()
    with LoopbackServer() as srv:
        srv.add("/a.mp4", data)
        web = dataclasses.replace(src, url=srv.url("/a.mp4"))
        user = acquire_source(web, tmp_path, hold=True)  # another build, rendering from it
        mine = acquire_source(web, tmp_path)
        assert len(srv.gets("/a.mp4")) == 1 and mine.path == user.path == download_path(web, tmp_path)
        assert discard_source(mine) is False and user.path.is_file()
        user.release()
        assert discard_source(mine) is True and not user.path.exists()
        local = acquire_source(src, tmp_path)  # synthetic: in the cache, but never "downloaded"
        assert discard_source(local) is False and local.path.is_file()
