"""Publishing a release's metadata to a Hugging Face Hub dataset repo (``orbit release publish``).

:func:`publish_release` uploads exactly the four files of a release folder (``release.json``,
``sources.parquet``, ``clips.parquet``, ``SUMMARY.md``) plus a dataset card (``README.md``)
in ONE commit, so the card never disagrees with the files beside it, and returns the commit
to pin: ``orbit build hf://USER/NAME@<commit>`` builds it for anyone.

* **Metadata only.** The folder must be a valid release (every rule and every clip's
  trajectory hash, :func:`orbit_dataset.release.io.load_release`) and hold nothing else:
  a video, a rendered clip, a sub-folder or any other file is *refused*
  (:class:`NotPublishableError` names each), never silently skipped, so what is uploaded
  is exactly what the folder shows. The files are copied to a private staging folder and
  validated *there*: the bytes checked are the bytes uploaded.
* **The card** says what the repo is (metadata, no video), each source's URL, licence and
  attribution, the content fingerprint, and how to build it; its YAML names the two parquet
  files as the Hub viewer's configs.
* **Hub calls** (``huggingface_hub`` 2.x): ``HfApi.create_repo(repo_type="dataset",
  exist_ok=True)``, ``create_branch(exist_ok=True)`` for a branch other than ``main``, and
  ``upload_folder`` (preupload, LFS or Xet for the parquet files, one NDJSON commit).
  Publishing an unchanged release again makes no commit (the Hub's file ids match) and
  returns the current commit. ``--private`` applies when the repo is created.
* **Token**: the given one, else the usual Hub login (``HF_TOKEN``, ``hf auth login``);
  none, or one the Hub refuses (401/403), raises :class:`HubAuthError` saying how to log in.
  Other Hub or network failures raise :class:`PublishError` with the Hub's message.

Library code: never prints; ``huggingface_hub``'s own progress bars are silenced while it runs.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from orbit_builder.sources.hub import parse_hf_url
from orbit_dataset.errors import HubAuthError, InvalidInputError, NotPublishableError, PublishError, ReleaseError
from orbit_dataset.release.io import load_release
from orbit_dataset.release.model import Release
from orbit_dataset.release.schema import CLIPS_FILE, RELEASE_JSON, SOURCES_FILE, SUMMARY_FILE

#: The files of a release folder: all that is ever uploaded, with the card.
RELEASE_FILES = (RELEASE_JSON, SOURCES_FILE, CLIPS_FILE, SUMMARY_FILE)
CARD_FILE = "README.md"
#: Suffixes named as videos in the refusal message (every other extra file is refused too).
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm", ".avi", ".m4v")
LOGIN_HINT = ("log in with `hf auth login` (a token with write access), set HF_TOKEN, or pass --token "
              "(https://huggingface.co/settings/tokens)")


@dataclass(frozen=True)
class PublishedRelease:
    """Where a release was published.

    Attributes:
        repo_id: ``USER/NAME`` (a dataset repo).
        branch: the branch the commit is on.
        commit_sha: the 40-hex commit holding the release files and the card.
        commit_url: the Hub's page of that commit.
        files: the paths uploaded (release files and ``README.md``).
        content_fingerprint: the release's content fingerprint.
        endpoint: the Hub it went to.
    """

    repo_id: str
    branch: str
    commit_sha: str
    commit_url: str
    files: tuple[str, ...]
    content_fingerprint: str
    endpoint: str

    @property
    def pinned_url(self) -> str:
        """``hf://USER/NAME@<commit>``: what ``orbit build`` takes to build exactly this."""
        return f"hf://{self.repo_id}@{self.commit_sha}"


def check_release_folder(folder) -> Release:
    """The release in ``folder``, validated, if the folder holds nothing but the release's files.

    Raises:
        NotPublishableError: not a folder, not a valid release (the rule broken is in the
            message), or it holds other files (videos, renders, sub-folders: each named).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise NotPublishableError(f"cannot publish {str(folder)!r}: it is not a folder (give the release folder "
                                  "that `orbit release author --out` wrote)")
    extra = sorted(p.name + ("/" if p.is_dir() else "") for p in folder.iterdir() if p.name not in RELEASE_FILES)
    if extra:
        videos = [e for e in extra if e.lower().endswith(VIDEO_SUFFIXES) or e.startswith(("videos/", "frames/"))]
        what = f" (videos or renders: {videos}; only metadata is ever published)" if videos else ""
        raise NotPublishableError(f"cannot publish {folder}: it holds files other than the release's {list(RELEASE_FILES)}:"
                                  f" {extra}{what}; move them out of the folder")
    try:
        return load_release(folder)
    except ReleaseError as exc:
        raise NotPublishableError(f"cannot publish {folder}: it is not a valid release: {exc}") from exc


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ").strip() or "-"


def dataset_card(release: Release, repo_id: str) -> str:
    """The README.md of the Hub repo: YAML metadata, what it is, sources and licences, how to build."""
    rows = "\n".join(f"| {_cell(s.id)} | {_cell(s.url)} | {_cell(s.license)} | {_cell(s.attribution)} |"
                     for s in release.sources.values())
    licences = sorted({s.license for s in release.sources.values()})
    desc = f"\n{release.description.strip()}\n" if release.description.strip() else ""
    cite = f"\n## Citation\n\n```\n{release.citation.strip()}\n```\n" if release.citation.strip() else ""
    return f"""---
pretty_name: "ORBIT release {release.name} {release.version}"
tags:
- orbit-dataset
- 360-video
- camera-pose
- metadata-only
configs:
- config_name: clips
  data_files: {CLIPS_FILE}
- config_name: sources
  data_files: {SOURCES_FILE}
---

# ORBIT release `{release.name}` {release.version}

**Metadata only.** This repository holds an ORBIT release: for each clip its source video's
URL and time range, ground-truth camera poses (`world_from_rig`, metres), the seed and spec of
its view trajectory, and fingerprints of its frames ({len(release.sources)} sources,
{len(release.clips)} clips, {release.n_frames} frames). It holds **no video and no rendered
frame**: `orbit build` fetches each source from its own URL, renders the clips on your machine
and checks every frame against the fingerprints.
{desc}
## Sources and licences

The videos stay with their owners, under their licences ({", ".join(licences)}); clips rendered
from them are derived works under the same terms.

| source | URL | licence | attribution |
|---|---|---|---|
{rows}

## Build it

```
pip install orbit-dataset
orbit build hf://{repo_id}@<commit> --out orbit
```

`<commit>` is the commit id of this revision (`orbit release publish` prints the full
`hf://{repo_id}@<commit>`; the repo's history lists it): a pinned commit builds the same
clips every time. `orbit build hf://{repo_id}` builds the latest revision. Inspect the metadata
with `orbit release info hf://...` after a build, or read `{SUMMARY_FILE}`.

Content fingerprint: `{release.fingerprint()}`
{cite}"""


def _hub_error(exc: BaseException, repo_id: str, endpoint: str) -> PublishError:
    response = getattr(exc, "response", None)
    status = getattr(response, "status_code", None)
    if status in (401, 403):
        return HubAuthError(f"the Hub at {endpoint} refused to let this token write to {repo_id} (HTTP {status}: "
                            f"{exc}); {LOGIN_HINT}")
    if status is None:
        return PublishError(f"could not reach the Hub at {endpoint} to publish {repo_id}: {exc}; check the "
                            "network (or --endpoint) and try again")
    return PublishError(f"the Hub at {endpoint} refused to publish {repo_id} (HTTP {status}): {exc}")


def publish_release(folder, repo_id: str, *, private: bool = False, branch: str = "main",
                    endpoint: str | None = None, token: str | None = None,
                    commit_message: str | None = None) -> PublishedRelease:
    """Upload the release in ``folder`` (metadata only) and its card to the dataset repo ``repo_id``.

    Args:
        folder: a release folder (as ``orbit release author --out`` writes it), holding only
            the release's files.
        repo_id: ``USER/NAME`` (or ``ORG/NAME``) of a dataset repo; created if missing.
        private: create the repo private (an existing repo keeps its visibility).
        branch: the branch to commit to (created from ``main`` if missing).
        endpoint: the Hub URL (default: ``HF_ENDPOINT`` or https://huggingface.co).
        token: a Hub token with write access (default: the usual login, ``HF_TOKEN``).
        commit_message: default ``"Publish ORBIT release <name> <version>"``.

    Returns:
        :class:`PublishedRelease` (``.pinned_url`` is ``hf://USER/NAME@<commit>``).

    Raises:
        NotPublishableError: the folder is not a valid release, or holds other files.
        InvalidInputError: ``repo_id`` is not ``OWNER/NAME``.
        HubAuthError: no token, or the Hub refused it (401/403).
        PublishError: any other Hub or network failure.
    """
    try:
        ref = parse_hf_url(f"hf://{repo_id}")
    except InvalidInputError:
        ref = None
    if ref is None or ref.revision is not None or ref.path or ref.repo_type != "dataset" or ref.repo_id != repo_id:
        raise InvalidInputError(f"--repo must be USER/NAME (a dataset repo id: letters, digits, '-', '_', '.'); "
                                f"got {repo_id!r}")
    check_release_folder(folder)  # refuse early, before any request
    try:
        import huggingface_hub  # lazy: heavy optional dependency
        from huggingface_hub import utils as hf_utils  # lazy: heavy optional dependency
        from huggingface_hub.errors import HfHubHTTPError, RepositoryNotFoundError  # lazy: heavy optional dependency
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise PublishError("publishing needs huggingface_hub: pip install 'huggingface-hub>=1.0'") from exc
    token = token or huggingface_hub.get_token()
    if not token:
        raise HubAuthError(f"no Hugging Face token to publish {repo_id} with: {LOGIN_HINT}")
    api = huggingface_hub.HfApi(endpoint=endpoint, token=token)
    where = api.endpoint
    with tempfile.TemporaryDirectory(prefix="orbit-publish-") as tmp:
        staging = Path(tmp) / "release"
        staging.mkdir()
        for name in RELEASE_FILES:
            shutil.copyfile(Path(folder) / name, staging / name)
        release = check_release_folder(staging)  # the bytes uploaded are the bytes checked
        (staging / CARD_FILE).write_text(dataset_card(release, repo_id), encoding="utf-8")
        quiet = not hf_utils.are_progress_bars_disabled()
        if quiet:
            hf_utils.disable_progress_bars()
        try:
            try:  # an existing repo is used as it is (create_repo's own fallback for that breaks off huggingface.co)
                api.repo_info(repo_id, repo_type="dataset")
            except RepositoryNotFoundError:
                api.create_repo(repo_id, repo_type="dataset", private=private, exist_ok=True)
            if branch != "main":
                api.create_branch(repo_id, branch=branch, repo_type="dataset", exist_ok=True)
            info = api.upload_folder(repo_id=repo_id, folder_path=staging, repo_type="dataset", revision=branch,
                                     commit_message=commit_message or
                                     f"Publish ORBIT release {release.name} {release.version}")
        except HfHubHTTPError as exc:
            raise _hub_error(exc, repo_id, where) from exc
        except ValueError as exc:  # e.g. the Hub found the card's YAML invalid
            raise PublishError(f"the Hub at {where} refused to publish {repo_id}: {exc}") from exc
        except Exception as exc:
            if type(exc).__module__.startswith("httpx"):  # connection refused, timeouts
                raise _hub_error(exc, repo_id, where) from exc
            raise
        finally:
            if quiet:
                hf_utils.enable_progress_bars()
    return PublishedRelease(repo_id=repo_id, branch=branch, commit_sha=info.oid, commit_url=info.commit_url,
                            files=(*RELEASE_FILES, CARD_FILE), content_fingerprint=release.fingerprint(),
                            endpoint=where)
