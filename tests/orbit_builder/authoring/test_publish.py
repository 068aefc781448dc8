"""orbit_builder.authoring.publish and `orbit release publish`, against the loopback fake Hub
(tests/support/hub_server.py) driven by huggingface_hub itself (Xet off: the LFS protocol).

Evidence independent of the code under test: the bytes on disk vs the bytes the fake Hub stored,
the fake Hub's request log, and a real `orbit build hf://...@<commit>` of what was published,
whose rows are compared with the release's clips.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from orbit_builder.authoring.publish import RELEASE_FILES, dataset_card, publish_release
from orbit_dataset.cli import main
from orbit_dataset.errors import HubAuthError, InvalidInputError, NotPublishableError
from orbit_dataset.release.io import load_release, write_release
from tests.support.hub_server import INITIAL_GITATTRIBUTES, WRITE_TOKEN, FakeHub
from tests.support.paths import REPO as REPO_ROOT


@pytest.fixture(autouse=True)
def _hermetic(monkeypatch, tmp_path):
    """No token, offline flag or endpoint from the environment; Xet off; nothing read or written under ~."""
    import huggingface_hub.constants as hf_constants

    for var in ("HF_HUB_OFFLINE", "HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_ENDPOINT"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    monkeypatch.setattr(hf_constants, "HF_TOKEN_PATH", str(tmp_path / "hf-home" / "token"))
    monkeypatch.setattr(hf_constants, "HF_HUB_DISABLE_XET", True)


@pytest.fixture
def hub():
    with FakeHub() as server:
        yield server


@pytest.fixture(scope="module")
def mini_folder(tmp_path_factory) -> Path:
    """The embedded mini release written to a folder (valid, no render needed)."""
    return write_release(load_release("mini"), tmp_path_factory.mktemp("rel") / "mini")


def _copy(folder: Path, dest: Path) -> Path:
    dest.mkdir(parents=True)
    for name in RELEASE_FILES:
        (dest / name).write_bytes((folder / name).read_bytes())
    return dest


def _rows(out: Path) -> dict:
    rows = {}
    for shard in sorted(out.glob("data/**/*.parquet")):
        for row in pq.read_table(shard).to_pylist():
            rows[row["clip_id"]] = row
    return rows


@pytest.mark.slow
def test_author_publish_then_build_from_the_hub(hub, tmp_path, monkeypatch, capsys):
    """author a tiny release -> `orbit release publish` -> `orbit build hf://user/NAME@<commit>`:
    the built rows are the release's clips; only metadata went up; republishing makes no commit."""
    rel_dir, cache = tmp_path / "rel", tmp_path / "cache"
    assert main(["release", "author", "--recipe", "mini", "--frames", "16", "--height", "64", "--out", str(rel_dir),
                 "--cache", str(cache), "--no-progress"]) == 0
    release = load_release(rel_dir)
    capsys.readouterr()
    monkeypatch.setenv("HF_TOKEN", WRITE_TOKEN)  # the usual Hub login
    assert main(["release", "publish", str(rel_dir), "--repo", "user/orbit-tiny", "--endpoint", hub.endpoint]) == 0
    out = capsys.readouterr().out
    pin = re.search(r"orbit build (hf://user/orbit-tiny@([0-9a-f]{40}))\n", out)
    assert pin, out
    url, sha = pin.groups()
    repo = hub.repos[("dataset", "user/orbit-tiny")]
    assert repo.refs["main"] == sha and not repo.private
    files = repo.commits[sha]
    assert set(files) == {".gitattributes", "README.md", *RELEASE_FILES}
    assert files[".gitattributes"] == INITIAL_GITATTRIBUTES  # the repo's own first commit, kept
    for name in RELEASE_FILES:
        assert files[name] == (rel_dir / name).read_bytes()
    # the parquet files went by LFS (PUT once each, content-addressed); nothing else, no video anywhere
    assert sorted(hub.uploaded) == sorted(hashlib.sha256(files[n]).hexdigest() for n in ("sources.parquet",
                                                                                         "clips.parquet"))
    assert not any(p.lower().endswith((".mp4", ".mkv", ".mov")) for p in files)
    assert not any(".mp4" in p for _, p, _ in hub.requests)
    assert all(h.get("authorization") == f"Bearer {WRITE_TOKEN}" for m, p, h in hub.requests
               if m == "POST" and p.startswith("/api/"))
    # the card: valid YAML naming the parquet configs, metadata only, each licence, how to build
    card = files["README.md"].decode()
    meta = yaml.safe_load(card.split("---\n")[1])
    assert {c["config_name"]: c["data_files"] for c in meta["configs"]} == {"clips": "clips.parquet",
                                                                            "sources": "sources.parquet"}
    assert "Metadata only" in card and "no video" in card
    assert "orbit build hf://user/orbit-tiny@<commit>" in card and release.fingerprint() in card
    for src in release.sources.values():
        assert f"| {src.id} | {src.url} | {src.license} |" in card
    assert hub.commit_messages[("dataset", "user/orbit-tiny")] == [
        f"Publish ORBIT release {release.name} {release.version}"]

    # anyone builds it from the pinned commit (a fresh process; no token; the endpoint from HF_ENDPOINT)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("HF_", "HUGGING"))}
    env.update(HF_ENDPOINT=hub.endpoint, HF_HOME=str(tmp_path / "other-home"), HF_HUB_DISABLE_XET="1",
               PYTHONPATH=str(REPO_ROOT))
    built = tmp_path / "orbit"
    proc = subprocess.run([sys.executable, "-m", "orbit_dataset", "build", url, "--out", str(built),
                           "--cache-dir", str(cache), "--workers", "1", "--quiet"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = _rows(built)
    assert sorted(rows) == sorted(c.id for c in release.clips)
    for clip in release.clips:
        row = rows[clip.id]
        assert row["trajectory_hash"] == clip.trajectory_hash and row["source_id"] == clip.source_id
        np.testing.assert_array_equal(np.asarray(row["source_times"]), clip.source_times)
        w = np.asarray(row["world_from_camera"], dtype=np.float64).reshape(-1, 4, 4)
        np.testing.assert_allclose(w[:, :3, 3], clip.world_from_rig[:, :3, 3], atol=1e-9)  # camera at the rig centre

    # the same release again: no new commit, the same pin
    n_commits = len(repo.commits)
    again = publish_release(rel_dir, "user/orbit-tiny", endpoint=hub.endpoint)
    assert again.commit_sha == sha and again.pinned_url == url and len(repo.commits) == n_commits


def test_refuses_videos_and_other_files_before_any_request(hub, mini_folder, tmp_path):
    for extra in ("clip.mp4", "videos/a.mp4", "notes.txt"):
        folder = _copy(mini_folder, tmp_path / extra.replace("/", "_"))
        (folder / extra).parent.mkdir(parents=True, exist_ok=True)
        (folder / extra).write_bytes(b"\x00" * 64)
        with pytest.raises(NotPublishableError) as err:
            publish_release(folder, "user/r", endpoint=hub.endpoint, token=WRITE_TOKEN)
        assert extra.split("/")[0] in str(err.value) and "move them out" in str(err.value)
        if extra.endswith(".mp4"):
            assert "only metadata is ever published" in str(err.value)
    assert hub.requests == []


def test_refuses_a_folder_that_is_not_a_valid_release(hub, mini_folder, tmp_path, capsys):
    with pytest.raises(NotPublishableError, match="not a folder"):
        publish_release(tmp_path / "nowhere", "user/r", endpoint=hub.endpoint, token=WRITE_TOKEN)
    with pytest.raises(NotPublishableError, match="not a folder"):
        publish_release("mini", "user/r", endpoint=hub.endpoint, token=WRITE_TOKEN)  # a name is no folder
    tampered = _copy(mini_folder, tmp_path / "tampered")
    meta = json.loads((tampered / "release.json").read_text())
    meta["description"] = "edited after authoring"
    (tampered / "release.json").write_text(json.dumps(meta))
    with pytest.raises(NotPublishableError, match="not a valid release"):
        publish_release(tampered, "user/r", endpoint=hub.endpoint, token=WRITE_TOKEN)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["release", "publish", str(empty), "--repo", "user/r", "--endpoint", hub.endpoint,
                 "--token", WRITE_TOKEN]) == 1
    assert "not a valid release" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match="USER/NAME"):
        publish_release(mini_folder, "user/r@main", endpoint=hub.endpoint, token=WRITE_TOKEN)
    assert hub.requests == []


def test_auth_failures_are_clear(hub, mini_folder, capsys):
    with pytest.raises(HubAuthError, match="hf auth login"):  # no token at all: refused before any request
        publish_release(mini_folder, "user/r", endpoint=hub.endpoint)
    assert hub.requests == []
    assert main(["release", "publish", str(mini_folder), "--repo", "user/r", "--endpoint", hub.endpoint,
                 "--token", "hf_not_a_valid_token"]) == 1
    err = capsys.readouterr().err
    assert "HTTP 401" in err and "hf auth login" in err and "Invalid credentials" in err
    assert ("dataset", "user/r") not in hub.repos
    with pytest.raises(HubAuthError, match="HTTP 403"):  # a valid token, someone else's namespace
        publish_release(mini_folder, "someone-else/r", endpoint=hub.endpoint, token=WRITE_TOKEN)
    hub.commit("user/existing", {"x.txt": b"x"})  # an existing public repo, a bad token: the upload is refused
    with pytest.raises(HubAuthError, match="HTTP 401"):
        publish_release(mini_folder, "user/existing", endpoint=hub.endpoint, token="hf_wrong")
    assert set(hub.repos[("dataset", "user/existing")].commits[hub.repos[("dataset", "user/existing")]
                                                               .refs["main"]]) == {"x.txt"}


def test_private_repo_and_branch(hub, mini_folder):
    done = publish_release(mini_folder, "user/p", private=True, branch="v2", endpoint=hub.endpoint,
                           token=WRITE_TOKEN)
    repo = hub.repos[("dataset", "user/p")]
    assert repo.private and done.branch == "v2" and repo.refs["v2"] == done.commit_sha
    assert set(repo.commits[repo.refs["main"]]) == {".gitattributes"}  # main untouched
    assert set(repo.commits[done.commit_sha]) == {".gitattributes", "README.md", *RELEASE_FILES}
    assert load_release(mini_folder).fingerprint() == done.content_fingerprint


def test_card_escapes_table_cells(mini_folder):
    import dataclasses

    rel = load_release(mini_folder)
    src = next(iter(rel.sources.values()))
    odd = dataclasses.replace(rel, sources={**rel.sources, src.id: dataclasses.replace(src, attribution="a | b\nc")})
    card = dataset_card(odd, "user/r")
    assert "a \\| b c" in card and yaml.safe_load(card.split("---\n")[1])["pretty_name"].startswith("ORBIT release")
