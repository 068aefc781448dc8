"""A minimal fake Hugging Face Hub on 127.0.0.1, for the ``hf://`` tests.

It answers exactly the requests ``huggingface_hub`` 2.x makes for ``snapshot_download`` and
``hf_hub_download`` (read from its source: ``hf_api.py``, ``file_download.py``,
``_snapshot_download.py``, ``utils/_http.py``)::

    GET  /api/{datasets|models|spaces}/{owner}/{name}/revision/{rev}     repo info: id, sha, siblings
    GET  /api/{datasets|models|spaces}/{owner}/{name}/tree/{rev}[/{dir}] file list (one page, no Link header)
    HEAD /[datasets/|spaces/]{owner}/{name}/resolve/{rev}/{path}         file metadata
    GET  /[datasets/|spaces/]{owner}/{name}/resolve/{rev}/{path}         file content
    GET  /cdn/{sha256}                                                   LFS content (byte ranges)

Small files answer ``/resolve`` themselves (``ETag`` = the git blob id, ``X-Repo-Commit``,
``Content-Length``). Files whose name ends in one of ``lfs_suffixes`` are "LFS" as on the real Hub:
``/resolve`` answers ``302`` to ``/cdn/<sha256>`` with ``X-Linked-Etag`` (the SHA-256),
``X-Linked-Size`` and ``X-Repo-Commit``. Errors carry the ``X-Error-Code`` header that
``huggingface_hub.utils.hf_raise_for_status`` maps: ``RepoNotFound`` (404), ``RevisionNotFound``
(404), ``EntryNotFound`` (404, with ``X-Repo-Commit``), ``GatedRepo`` (401 without a token, 403
with one). As on the Hub, a gated repo's metadata (info, tree) stays public; its files do not.

    with FakeHub() as hub:
        sha1 = hub.commit("org/meta", {"release.json": b"...", "clips.parquet": b"..."})
        sha2 = hub.commit("org/meta", {...})        # a second commit on main (a full snapshot)
        hub.endpoint                                 # "http://127.0.0.1:<port>"
        hub.requests                                 # [(method, path, headers), ...] (header names lower-cased)
        hub.inject("/revision/", 500)                # the next matching request gets 500 (once)
        hub.drop("/cdn/", after=10_000)              # the next matching GET closes after 10 kB
        hub.corrupt("/cdn/")                         # matching GETs serve flipped bytes (same length)
        hub.throttle("/cdn/", 100_000)               # matching GETs at 100 kB/s (None: full speed)

Each commit is a full snapshot of the repo's files (``{path: bytes}``); its sha is 40 hex digits
derived from the parent and the content, and the branch (``main`` by default) moves to it.

Uploads: the requests ``HfApi.create_repo`` / ``create_branch`` / ``upload_folder`` /
``upload_file`` make with the Xet protocol off (``HF_HUB_DISABLE_XET=1``, or
``huggingface_hub.constants.HF_HUB_DISABLE_XET = True``; read from ``hf_api.py``,
``_commit_api.py``, ``lfs.py``)::

    POST /api/repos/create                              {name, organization, type, visibility}: 200 {url}, 409 exists
    POST /api/{type}s/{owner}/{name}/branch/{branch}    {startingPoint?}: 200, 409 exists
    POST /api/validate-yaml                             {content, repoType}: the card's YAML front matter parses
    POST /api/{type}s/{owner}/{name}/preupload/{rev}    {files: [{path, sample, size}]}: uploadMode, oid
    POST /[datasets/|spaces/]{owner}/{name}.git/info/lfs/objects/batch   LFS batch: basic transfer actions
    PUT  /lfs-upload/{sha256}                           LFS content (checked against its sha256 and size)
    POST /lfs-verify                                    {oid, size}: 200 when stored
    POST /api/{type}s/{owner}/{name}/commit/{rev}       NDJSON: header, file (base64), lfsFile, deletedFile/Folder

Writes need ``Authorization: Bearer <token>`` with a token of ``hub.tokens`` (``{token: user}``,
default ``{WRITE_TOKEN: "user"}``): none or another answers ``401`` (as the Hub: "Invalid
credentials in Authorization header"); a repo outside the user's namespace answers ``403``. A
private repo (``visibility="private"``) answers reads without a valid token with ``401``
``RepoNotFound``. ``hub.commit_messages[(repo_type, repo_id)]`` keeps each pushed commit's
summary; ``hub.uploaded`` the paths of LFS blobs PUT, in order.
"""

from __future__ import annotations

import base64
import hashlib
import json
import socket
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import unquote, urlsplit

TYPE_SEGMENTS = {"datasets": "dataset", "models": "model", "spaces": "space"}
URL_PREFIX = {"dataset": "datasets/", "space": "spaces/", "model": ""}
LFS_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm", ".parquet", ".bin")
#: The token that may write by default (``FakeHub(tokens=...)`` to change).
WRITE_TOKEN = "hf_fake_write_token"
#: What the Hub puts in a new repo's first commit.
INITIAL_GITATTRIBUTES = b"*.parquet filter=lfs diff=lfs merge=lfs -text\n*.mp4 filter=lfs diff=lfs merge=lfs -text\n"


def git_blob_id(data: bytes) -> str:
    """The git object id of a blob (what the Hub sends as a small file's ETag)."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


@dataclass
class Repo:
    repo_id: str
    repo_type: str
    commits: dict = field(default_factory=dict)   # sha -> {path: bytes}
    refs: dict = field(default_factory=dict)      # branch or tag -> sha
    gated: bool = False
    private: bool = False


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    server_version = "fake-hub/1"

    def log_message(self, *args):  # quiet
        pass

    # -- plumbing ---------------------------------------------------------------------------------
    def _reply(self, code: int, body: bytes = b"", headers: dict | None = None, *, head: bool = False,
               content_type: str = "application/json"):
        self.send_response(code)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if not head and body:
            self.wfile.write(body)

    def _error(self, code: int, error_code: str | None, message: str, extra: dict | None = None, *, head=False):
        headers = {"X-Error-Message": message, **(extra or {})}
        if error_code:
            headers["X-Error-Code"] = error_code
        self._reply(code, json.dumps({"error": message}).encode(), headers, head=head)

    def do_HEAD(self):
        self._dispatch(head=True)

    def do_GET(self):
        self._dispatch(head=False)

    def _dispatch(self, head: bool):
        hub: FakeHub = self.server.hub
        hub.requests.append((self.command, self.path, {k.lower(): v for k, v in self.headers.items()}))
        path = urlsplit(self.path).path
        fault = hub._take("status", path)
        if fault is not None:
            return self._error(fault, None, f"injected error {fault}", head=head)
        segs = [unquote(s) for s in path.strip("/").split("/")]
        if segs and segs[0] == "api" and len(segs) >= 4 and segs[1] in TYPE_SEGMENTS:
            return self._api(TYPE_SEGMENTS[segs[1]], f"{segs[2]}/{segs[3]}", segs[4:], head)
        if segs and segs[0] == "cdn" and len(segs) == 2:
            return self._cdn(segs[1], path, head)
        repo_type = "model"
        if segs and segs[0] in ("datasets", "spaces"):
            repo_type, segs = TYPE_SEGMENTS[segs[0]], segs[1:]
        if len(segs) >= 5 and segs[2] == "resolve":
            return self._resolve(repo_type, f"{segs[0]}/{segs[1]}", segs[3], "/".join(segs[4:]), head)
        return self._error(404, None, f"no such route {path}", head=head)

    def _lookup(self, repo_type: str, repo_id: str, rev: str | None, head: bool):
        """(repo, sha) or None after answering the error."""
        repo = self.server.hub.repos.get((repo_type, repo_id))
        if repo is None:
            self._error(404, "RepoNotFound", "Repository not found", head=head)
            return None
        if repo.private and self._user() is None:
            self._error(401, "RepoNotFound", "Repository not found", head=head)
            return None
        rev = rev or "main"
        sha = repo.refs.get(rev, rev if rev in repo.commits else None)
        if sha is None:
            self._error(404, "RevisionNotFound", f"Invalid rev id: {rev}", head=head)
            return None
        return repo, sha

    # -- /api ---------------------------------------------------------------------------------------
    def _api(self, repo_type: str, repo_id: str, rest: list, head: bool):
        if not rest or rest[0] == "revision":
            found = self._lookup(repo_type, repo_id, rest[1] if len(rest) > 1 else None, head)
            if found is None:
                return
            repo, sha = found
            info = {"_id": hashlib.sha1(repo_id.encode()).hexdigest()[:24], "id": repo_id, "sha": sha,
                    "private": False, "gated": "auto" if repo.gated else False, "disabled": False,
                    "lastModified": "2024-01-01T00:00:00.000Z", "tags": [],
                    "siblings": [{"rfilename": p} for p in sorted(repo.commits[sha])]}
            return self._reply(200, json.dumps(info).encode(), head=head)
        if rest[0] == "tree" and len(rest) >= 2:
            found = self._lookup(repo_type, repo_id, rest[1], head)
            if found is None:
                return
            repo, sha = found
            base = "/".join(rest[2:]).strip("/")
            files = repo.commits[sha]
            prefix = f"{base}/" if base else ""
            entries, dirs = [], set()
            for p in sorted(files):
                if not p.startswith(prefix):
                    continue
                parts = p.split("/")
                for i in range(1, len(parts)):
                    d = "/".join(parts[:i])
                    if d.startswith(prefix) and d not in dirs:
                        dirs.add(d)
                        entries.append({"type": "directory", "oid": hashlib.sha1(d.encode()).hexdigest(),
                                        "size": 0, "path": d})
                entries.append(self.server.hub._tree_entry(p, files[p]))
            if base and not entries:
                return self._error(404, "EntryNotFound", f"{base} does not exist on {sha}",
                                   {"X-Repo-Commit": sha}, head=head)
            return self._reply(200, json.dumps(entries).encode(), head=head)
        return self._error(404, None, f"unknown api route {rest}", head=head)

    # -- /resolve and /cdn ----------------------------------------------------------------------------
    def _resolve(self, repo_type: str, repo_id: str, rev: str, filename: str, head: bool):
        hub: FakeHub = self.server.hub
        found = self._lookup(repo_type, repo_id, rev, head)
        if found is None:
            return
        repo, sha = found
        if repo.gated:
            kind = "dataset" if repo_type == "dataset" else repo_type
            if self.headers.get("Authorization"):
                return self._error(403, "GatedRepo", f"Access to {kind} {repo_id} is restricted and you are not "
                                   "in the authorized list. Visit the repo page to ask for access.", head=head)
            return self._error(401, "GatedRepo", f"Access to {kind} {repo_id} is restricted. You must have access "
                               "to it and be authenticated to access it. Please log in.", head=head)
        data = repo.commits[sha].get(filename)
        if data is None:
            return self._error(404, "EntryNotFound", "Entry not found", {"X-Repo-Commit": sha}, head=head)
        common = {"X-Repo-Commit": sha, "ETag": f'"{git_blob_id(data)}"', "Accept-Ranges": "bytes"}
        if hub.is_lfs(filename):
            digest = hashlib.sha256(data).hexdigest()
            hub.blobs[digest] = data
            return self._reply(302, b"", {**common, "Location": f"/cdn/{digest}",
                                          "X-Linked-Etag": f'"{digest}"', "X-Linked-Size": str(len(data))},
                               head=head)
        return self._send_body(data, common, head, self.path)

    def _cdn(self, digest: str, path: str, head: bool):
        data = self.server.hub.blobs.get(digest)
        if data is None:
            return self._error(404, None, "no such blob", head=head)
        return self._send_body(data, {"ETag": f'"{digest}"', "Accept-Ranges": "bytes"}, head, path,
                               content_type="application/octet-stream")

    def _send_body(self, data: bytes, headers: dict, head: bool, path: str,
                   content_type: str = "application/octet-stream"):
        hub: FakeHub = self.server.hub
        total, start, code = len(data), 0, 200
        rng = self.headers.get("Range")
        if rng and rng.startswith("bytes="):
            a, _, _b = rng[6:].partition("-")
            start = int(a or 0)
            if start >= total:
                return self._reply(416, b"", {"Content-Range": f"bytes */{total}"}, head=head)
            code = 206
            headers = {**headers, "Content-Range": f"bytes {start}-{total - 1}/{total}"}
        body = data[start:]
        if not head and hub._take("corrupt", path, consume=False):
            body = bytes(b ^ 0xFF for b in body)
        drop = None if head else hub._take("drop", path)
        self.send_response(code)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        for k, v in headers.items():
            self.send_header(k, v)
        self.end_headers()
        if head:
            return
        rate = hub._take("rate", path, consume=False)
        if drop is None and rate:
            for i in range(0, len(body), 16384):
                self.wfile.write(body[i:i + 16384])
                self.wfile.flush()
                time.sleep(16384 / rate)
            return
        if drop is None:
            self.wfile.write(body)
            return
        self.wfile.write(body[:drop])
        self.wfile.flush()
        self.close_connection = True
        try:
            self.connection.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    # -- uploads ----------------------------------------------------------------------------------------
    def _user(self) -> str | None:
        auth = self.headers.get("Authorization") or ""
        return self.server.hub.tokens.get(auth[7:]) if auth.startswith("Bearer ") else None

    def _body(self) -> bytes:
        if "chunked" in (self.headers.get("Transfer-Encoding") or "").lower():
            out = bytearray()
            while True:
                size = int(self.rfile.readline().split(b";")[0].strip() or b"0", 16)
                if size == 0:
                    while self.rfile.readline() not in (b"\r\n", b"\n", b""):
                        pass
                    return bytes(out)
                out += self.rfile.read(size)
                self.rfile.readline()
        return self.rfile.read(int(self.headers.get("Content-Length") or 0))

    def do_PUT(self):
        self._dispatch_write("PUT")

    def do_POST(self):
        self._dispatch_write("POST")

    def _dispatch_write(self, method: str):
        hub: FakeHub = self.server.hub
        body = self._body()
        hub.requests.append((method, self.path, {k.lower(): v for k, v in self.headers.items()}))
        path = urlsplit(self.path).path
        fault = hub._take("status", path)
        if fault is not None:
            return self._error(fault, None, f"injected error {fault}")
        segs = [unquote(s) for s in path.strip("/").split("/")]
        if method == "PUT" and len(segs) == 2 and segs[0] == "lfs-upload":
            return self._lfs_put(segs[1], body)
        if segs == ["lfs-verify"]:
            oid = json.loads(body).get("oid")
            return self._reply(200 if oid in hub.blobs else 404, b"{}")
        user = self._user()
        if user is None:  # every other write needs a valid token
            return self._error(401, None, "Invalid credentials in Authorization header")
        if segs == ["api", "validate-yaml"]:
            return self._validate_yaml(json.loads(body))
        if segs == ["api", "repos", "create"]:
            return self._create_repo(user, json.loads(body))
        if len(segs) >= 6 and segs[0] == "api" and segs[1] in TYPE_SEGMENTS:
            repo_type, repo_id, action = TYPE_SEGMENTS[segs[1]], f"{segs[2]}/{segs[3]}", segs[4]
            rev = "/".join(segs[5:])
            if action in ("preupload", "commit", "branch"):
                repo = self._writable(user, repo_type, repo_id, None if action == "branch" else rev)
                if repo is not None:
                    return getattr(self, f"_{action}")(repo, rev, body)
                return None
        if len(segs) >= 6 and segs[-4:] == ["info", "lfs", "objects", "batch"]:
            repo_type = "model"
            if segs[0] in ("datasets", "spaces"):
                repo_type, segs = TYPE_SEGMENTS[segs[0]], segs[1:]
            if len(segs) == 6 and segs[1].endswith(".git"):
                if self._writable(user, repo_type, f"{segs[0]}/{segs[1][:-4]}", None) is not None:
                    return self._lfs_batch(json.loads(body))
                return None
        return self._error(404, None, f"no such route {method} {path}")

    def _writable(self, user: str, repo_type: str, repo_id: str, rev: str | None):
        """The repo if ``user`` may write to it (and ``rev`` exists), else None after answering."""
        repo = self.server.hub.repos.get((repo_type, repo_id))
        if repo is None:
            self._error(404, "RepoNotFound", "Repository not found")
            return None
        if repo_id.split("/")[0] != user:
            self._error(403, None, f"You don't have the rights to write to {repo_id}")
            return None
        if rev is not None and rev not in repo.refs:
            self._error(404, "RevisionNotFound", f"Invalid rev id: {rev}")
            return None
        return repo

    def _validate_yaml(self, payload: dict):
        import yaml  # a test helper: pyyaml is a dependency of huggingface_hub

        text = payload.get("content", "")
        errors = []
        if text.startswith("---\n"):
            try:
                meta = yaml.safe_load(text[4:text.index("\n---", 3)])
                if not isinstance(meta, dict):
                    errors.append({"message": "metadata must be a mapping"})
            except (ValueError, yaml.YAMLError) as exc:
                errors.append({"message": f"invalid YAML: {exc}"})
        code = 400 if errors else 200
        self._reply(code, json.dumps({"errors": errors, "warnings": []}).encode())

    def _create_repo(self, user: str, payload: dict):
        hub: FakeHub = self.server.hub
        repo_type = payload.get("type") or "model"
        repo_id = f"{payload.get('organization') or user}/{payload['name']}"
        url = f"{hub.endpoint}/{URL_PREFIX[repo_type]}{repo_id}"
        if repo_id.split("/")[0] != user:
            return self._error(403, None, f"You don't have the rights to create a repo under {repo_id.split('/')[0]}")
        if (repo_type, repo_id) in hub.repos:
            return self._reply(409, json.dumps({"error": "You already created this repo", "url": url}).encode(),
                               {"X-Error-Message": "You already created this repo"})
        hub.commit(repo_id, {".gitattributes": INITIAL_GITATTRIBUTES}, repo_type=repo_type)
        hub.repos[(repo_type, repo_id)].private = payload.get("visibility") == "private"
        self._reply(200, json.dumps({"url": url, "name": repo_id, "id": repo_id}).encode())

    def _branch(self, repo: Repo, branch: str, body: bytes):
        if branch in repo.refs:
            return self._error(409, None, f"Reference refs/heads/{branch} already exists")
        start = (json.loads(body or b"{}") or {}).get("startingPoint") or "main"
        repo.refs[branch] = repo.refs.get(start, start)
        self._reply(200, b"{}")

    def _preupload(self, repo: Repo, rev: str, body: bytes):
        hub: FakeHub = self.server.hub
        current = repo.commits[repo.refs[rev]]
        out = []
        for f in json.loads(body)["files"]:
            lfs = hub.is_lfs(f["path"]) or f["size"] > 10_000_000
            old = current.get(f["path"])
            oid = None if old is None else (hashlib.sha256(old).hexdigest() if lfs else git_blob_id(old))
            out.append({"path": f["path"], "uploadMode": "lfs" if lfs else "regular", "shouldIgnore": False,
                        "oid": oid})
        self._reply(200, json.dumps({"files": out, "commitOid": repo.refs[rev]}).encode())

    def _lfs_batch(self, payload: dict):
        hub: FakeHub = self.server.hub
        objects = []
        for o in payload["objects"]:
            entry = {"oid": o["oid"], "size": o["size"], "authenticated": True}
            if o["oid"] not in hub.blobs:
                entry["actions"] = {"upload": {"href": f"{hub.endpoint}/lfs-upload/{o['oid']}", "header": {}},
                                    "verify": {"href": f"{hub.endpoint}/lfs-verify", "header": {}}}
            objects.append(entry)
        self._reply(200, json.dumps({"transfer": "basic", "objects": objects}).encode(),
                    content_type="application/vnd.git-lfs+json")

    def _lfs_put(self, oid: str, body: bytes):
        if hashlib.sha256(body).hexdigest() != oid:
            return self._error(400, None, f"content does not match its sha256 {oid}")
        self.server.hub.blobs[oid] = body
        self.server.hub.uploaded.append(oid)
        self._reply(200, b"")

    def _commit(self, repo: Repo, rev: str, body: bytes):
        hub: FakeHub = self.server.hub
        lines = [json.loads(line) for line in body.splitlines() if line.strip()]
        if not lines or lines[0].get("key") != "header":
            return self._error(400, None, "the first NDJSON line must be the commit header")
        header = lines[0]["value"]
        parent = repo.refs[rev]
        if header.get("parentCommit") not in (None, parent):
            return self._error(412, None, f"parent commit {header['parentCommit']} is not the head {parent}")
        files = dict(repo.commits[parent])
        for line in lines[1:]:
            key, value = line["key"], line["value"]
            if key == "file":
                files[value["path"]] = base64.b64decode(value["content"])
            elif key == "lfsFile":
                blob = hub.blobs.get(value["oid"])
                if blob is None or len(blob) != value["size"]:
                    return self._error(422, None, f"LFS object {value['oid']} of {value['path']} was not uploaded")
                files[value["path"]] = blob
            elif key == "deletedFile":
                files.pop(value["path"], None)
            elif key == "deletedFolder":
                files = {p: v for p, v in files.items() if not p.startswith(value["path"].rstrip("/") + "/")}
            else:
                return self._error(400, None, f"unknown commit operation {key!r}")
        sha = hub.commit(repo.repo_id, files, repo_type=repo.repo_type, branch=rev)
        hub.commit_messages.setdefault((repo.repo_type, repo.repo_id), []).append(header.get("summary"))
        url = f"{hub.endpoint}/{URL_PREFIX[repo.repo_type]}{repo.repo_id}/commit/{sha}"
        self._reply(200, json.dumps({"commitUrl": url, "commitOid": sha, "pullRequestUrl": None}).encode())


class FakeHub:
    """A threaded fake Hub on an ephemeral loopback port (see the module docstring)."""

    def __init__(self, lfs_suffixes: tuple = LFS_SUFFIXES, tokens: dict | None = None):
        self.tokens: dict = dict(tokens if tokens is not None else {WRITE_TOKEN: "user"})
        self.commit_messages: dict = {}
        self.uploaded: list = []
        self.repos: dict = {}
        self.blobs: dict = {}
        self.requests: list = []
        self.lfs_suffixes = tuple(lfs_suffixes)
        self._faults: list = []          # [kind, substring, value]
        self._lock = threading.Lock()
        self._server = None
        self._thread = None

    # -- lifecycle ------------------------------------------------------------------------------------
    def __enter__(self) -> "FakeHub":
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
        self._server.daemon_threads = True
        self._server.hub = self
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._server.shutdown()
        self._server.server_close()

    @property
    def endpoint(self) -> str:
        """The base URL to pass as ``endpoint=`` (no trailing slash)."""
        return f"http://127.0.0.1:{self._server.server_address[1]}"

    # -- content ---------------------------------------------------------------------------------------
    def commit(self, repo_id: str, files: dict, *, repo_type: str = "dataset", branch: str = "main") -> str:
        """Make ``files`` (``{path in repo: bytes}``) the new full snapshot of ``branch``; return its sha."""
        repo = self.repos.setdefault((repo_type, repo_id), Repo(repo_id, repo_type))
        h = hashlib.sha1(f"{repo_type}:{repo_id}:{repo.refs.get(branch, '')}:{len(repo.commits)}".encode())
        for p in sorted(files):
            h.update(p.encode() + b"\0" + hashlib.sha256(files[p]).digest())
        sha = h.hexdigest()
        repo.commits[sha] = {str(p): bytes(v) for p, v in files.items()}
        repo.refs[branch] = sha
        return sha

    def tag(self, repo_id: str, name: str, sha: str, *, repo_type: str = "dataset") -> None:
        """Point the ref ``name`` (a tag or branch) at commit ``sha``."""
        self.repos[(repo_type, repo_id)].refs[name] = sha

    def gate(self, repo_id: str, *, repo_type: str = "dataset") -> None:
        """Make the repo's files need an accepted access request (401/403 ``GatedRepo``)."""
        self.repos.setdefault((repo_type, repo_id), Repo(repo_id, repo_type)).gated = True

    def is_lfs(self, path: str) -> bool:
        return path.lower().endswith(self.lfs_suffixes)

    def _tree_entry(self, path: str, data: bytes) -> dict:
        entry = {"type": "file", "oid": git_blob_id(data), "size": len(data), "path": path}
        if self.is_lfs(path):
            entry["lfs"] = {"oid": hashlib.sha256(data).hexdigest(), "size": len(data), "pointerSize": 134}
        return entry

    # -- faults ----------------------------------------------------------------------------------------
    def inject(self, match: str, status: int, times: int = 1) -> None:
        """Answer the next ``times`` requests whose path contains ``match`` with ``status``."""
        with self._lock:
            self._faults += [["status", match, status] for _ in range(times)]

    def drop(self, match: str, after: int) -> None:
        """Close the connection of the next matching body download after ``after`` bytes."""
        with self._lock:
            self._faults.append(["drop", match, int(after)])

    def corrupt(self, match: str) -> None:
        """Serve every matching body with each byte inverted (same length, wrong content)."""
        with self._lock:
            self._faults.append(["corrupt", match, True])

    def throttle(self, match: str, rate: float | None) -> None:
        """Serve matching bodies at ``rate`` bytes per second (None: full speed again)."""
        with self._lock:
            self._faults = [f for f in self._faults if not (f[0] == "rate" and f[1] == match)]
            if rate:
                self._faults.append(["rate", match, float(rate)])

    def _take(self, kind: str, path: str, consume: bool = True):
        with self._lock:
            for i, (k, match, value) in enumerate(self._faults):
                if k == kind and match in path:
                    if consume:
                        del self._faults[i]
                    return value
        return None

    def count(self, match: str = "") -> int:
        """How many requests so far had ``match`` in their path."""
        return sum(1 for _, p, _ in self.requests if match in p)
