"""A local stand-in for the parts of the Hugging Face Hub HTTP API that ``huggingface_hub`` uses, for offline tests.

:class:`LocalHub` keeps model repositories in memory and serves, on ``127.0.0.1``, ``create_repo``, the ``preupload``
and NDJSON ``commit`` behind ``create_commit`` / ``upload_file`` / ``upload_folder`` (every file "regular": its bytes
come base64-encoded in the commit, never through LFS or Xet), README validation, ``model_info`` / ``repo_info``,
``list_repo_tree`` / ``list_repo_files`` and the ``/resolve`` HEAD and GET of ``hf_hub_download`` / ``file_exists``.
Missing repositories, revisions and files answer 404 with the Hub's ``X-Error-Code``, so the client raises
``RepositoryNotFoundError``, ``RevisionNotFoundError`` and ``RemoteEntryNotFoundError``. Any token is accepted;
datasets and Spaces answer 400. ``huggingface_hub`` reads its environment (``HF_ENDPOINT``, ``HF_HUB_CACHE``,
``HF_HUB_OFFLINE``, ``HF_HUB_DISABLE_XET``, ``HF_HUB_DISABLE_TELEMETRY``) into ``huggingface_hub.constants`` at
import, so a test patches the constants too, with :meth:`LocalHub.patch_client`::

    def test_push(tmp_path, monkeypatch):
        with LocalHub() as hub:
            hub.patch_client(monkeypatch, cache_dir=tmp_path / "hf-cache")
            HfApi(token="test").create_repo("user/repo", exist_ok=True)  # or HfApi(endpoint=hub.endpoint)
            ...
            assert hub.files("user/repo")["skill.pt"] == data

Passing ``endpoint=hub.endpoint`` (and ``cache_dir=``) alone is not enough: unless telemetry is disabled the client
fetches ``{constants.ENDPOINT}/api/agent-harnesses`` (huggingface.co) for its user agent, and with ``hf_xet``
installed ``upload_folder`` opens an ``hf_xet`` session and skips README validation. ``patch_client`` stops both.
"""

from __future__ import annotations

import base64
import hashlib
import json
import threading
from datetime import datetime, timezone
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

GITATTRIBUTES = b"*.bin filter=lfs diff=lfs merge=lfs -text\n*.pt filter=lfs diff=lfs merge=lfs -text\n"
Response = tuple[int, bytes, dict[str, str]]


def git_sha1(data: bytes) -> str:
    """The git blob id of ``data``: the Hub's ``ETag`` and ``oid`` of a regular file.

    :param data: the file's bytes
    """
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _json(value: Any, status: int = 200) -> Response:
    return status, json.dumps(value).encode(), {"Content-Type": "application/json"}


class HubError(Exception):
    """An error answer: ``status``, with ``message`` as ``X-Error-Message``, ``code`` as ``X-Error-Code``, ``commit``
    as ``X-Repo-Commit``."""

    def __init__(self, status: int, message: str, code: str | None = None, commit: str | None = None) -> None:
        super().__init__(message)
        headers = {"X-Error-Message": message, **({"X-Error-Code": code} if code else {})}
        headers |= {"X-Repo-Commit": commit} if commit else {}
        self.response: Response = (status, json.dumps({"error": message}).encode(), headers)


class _Repo:
    """A repository: its commits (sha -> files, oldest first) and visibility."""

    def __init__(self, repo_id: str, private: bool, files: dict[str, bytes]) -> None:
        self.id, self.private, self.modified = repo_id, private, ""
        self.history: dict[str, dict[str, bytes]] = {}
        self.commit(files, "initial commit")

    @property
    def head(self) -> str:
        return next(reversed(self.history))

    def commit(self, files: dict[str, bytes], message: str) -> str:
        blobs = sorted((path, git_sha1(data)) for path, data in files.items())
        key = [self.id, self.head if self.history else "", len(self.history), message, blobs]
        sha = hashlib.sha1(json.dumps(key).encode()).hexdigest()
        self.history[sha] = files
        self.modified = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.000Z")
        return sha

    def resolve(self, revision: str) -> tuple[str, dict[str, bytes]]:
        sha = self.head if revision == "main" else revision
        if sha not in self.history:
            raise HubError(404, f"Invalid rev id: {revision}", "RevisionNotFound")
        return sha, self.history[sha]


class LocalHub:
    """An in-memory Hub on ``127.0.0.1``; as a context manager it serves inside the ``with`` block.

    :param gitattributes: start new repositories, as the Hub does, with a commit of a ``.gitattributes``
    """

    def __init__(self, gitattributes: bool = True) -> None:
        self.initial = {".gitattributes": GITATTRIBUTES} if gitattributes else {}
        self.endpoint = ""  # "http://127.0.0.1:<port>" once started
        self.requests: list[tuple[str, str]] = []  # (method, unquoted path) of every request
        self._repos: dict[str, _Repo] = {}
        self._lock = threading.Lock()
        self._server: ThreadingHTTPServer | None = None

    def start(self) -> LocalHub:
        """Serve on a free port in a daemon thread and set :attr:`endpoint`."""
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), type("Handler", (_Handler,), {"hub": self}))
        self._server.daemon_threads = True
        self.endpoint = f"http://127.0.0.1:{self._server.server_address[1]}"
        threading.Thread(target=self._server.serve_forever, name="local-hub", daemon=True).start()
        return self

    def stop(self) -> None:
        """Stop serving (``serve_forever`` has returned when this does) and close the socket."""
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None

    def __enter__(self) -> LocalHub:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def patch_client(self, monkeypatch: Any, cache_dir: str | Path) -> None:
        """Point ``huggingface_hub`` at this server for one test: endpoint, cache, online, no Xet, no telemetry.

        :param monkeypatch: pytest's ``monkeypatch`` fixture (undone after the test)
        :param cache_dir: the download cache (``HF_HUB_CACHE``)
        """
        from huggingface_hub import constants

        env = {"HF_ENDPOINT": self.endpoint, "HF_HUB_CACHE": str(cache_dir), "HF_HUB_DISABLE_TELEMETRY": "1"}
        for name, value in {**env, "HF_HUB_DISABLE_XET": "1", "HF_XET_TELEMETRY_ENABLED": "0"}.items():
            monkeypatch.setenv(name, value)
        for name in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE"):
            monkeypatch.delenv(name, raising=False)
        template = self.endpoint + "/{repo_id}/resolve/{revision}/{filename}"
        patched: dict[str, object] = {"ENDPOINT": self.endpoint, "HUGGINGFACE_CO_URL_TEMPLATE": template}
        for name, constant in {**patched, "HF_HUB_CACHE": str(cache_dir), "HF_HUB_OFFLINE": False}.items():
            monkeypatch.setattr(constants, name, constant)
        for name in ("HF_HUB_DISABLE_XET", "HF_HUB_DISABLE_TELEMETRY"):
            monkeypatch.setattr(constants, name, True)

    def create(self, repo_id: str, files: dict[str, bytes] | None = None, private: bool = False) -> str:
        """Create ``repo_id`` without HTTP (ValueError if it exists), then commit ``files``; return the head sha.

        :param repo_id: ``<namespace>/<name>``
        :param files: path in the repository -> bytes
        :param private: the repository's visibility
        """
        with self._lock:
            if repo_id in self._repos:
                raise ValueError(f"repository {repo_id} exists")
            repo = self._repos[repo_id] = _Repo(repo_id, private, dict(self.initial))
            if files:
                repo.commit({**self.initial, **files}, "add files")
            return repo.head

    def files(self, repo_id: str, revision: str = "main") -> dict[str, bytes]:
        """A copy of the files of ``repo_id`` at ``revision`` (``"main"`` or a commit sha); KeyError if there are none.

        :param repo_id: ``<namespace>/<name>``
        :param revision: ``"main"`` or a commit sha
        """
        with self._lock:
            repo = self._repos[repo_id]
            return dict(repo.history[repo.head if revision == "main" else revision])

    def head(self, repo_id: str) -> str:
        """The commit sha of ``main`` in ``repo_id`` (each commit makes a new one).

        :param repo_id: ``<namespace>/<name>``
        """
        return self._repos[repo_id].head

    def route(self, method: str, parts: list[str], query: dict[str, list[str]], body: bytes) -> Response:
        """Answer one request (``parts``: the path's unquoted segments) as (status, body, headers); raise HubError."""
        with self._lock:
            self.requests.append((method, "/" + "/".join(parts)))
            if method == "POST" and parts == ["api", "repos", "create"]:
                return self._create_repo(json.loads(body))
            if method == "POST" and parts == ["api", "validate-yaml"]:
                return _json({"errors": [], "warnings": []})
            if parts[0] in ("datasets", "spaces") or parts[:2] in (["api", "datasets"], ["api", "spaces"]):
                raise HubError(400, "LocalHub only serves model repositories")
            if parts[:2] == ["api", "models"] and len(parts) >= 4:
                return self._api(method, self._repo("/".join(parts[2:4])), parts[4:], query, body)
            if method in ("GET", "HEAD") and len(parts) >= 5 and parts[2] == "resolve":
                sha, files = self._repo("/".join(parts[:2])).resolve(parts[3])
                if (filename := "/".join(parts[4:])) not in files:
                    raise HubError(404, "Entry not found", "EntryNotFound", commit=sha)
                etag = f'"{git_sha1(files[filename])}"'
                return 200, files[filename], {"X-Repo-Commit": sha, "ETag": etag, "Content-Type": "application/octet-stream"}
            raise HubError(404, f"LocalHub has no route for {method} /{'/'.join(parts)}")

    def _repo(self, repo_id: str) -> _Repo:
        if repo_id not in self._repos:
            raise HubError(404, "Repository not found", "RepoNotFound")
        return self._repos[repo_id]

    def _create_repo(self, payload: dict[str, Any]) -> Response:
        if payload.get("type", "model") != "model" or not payload.get("organization"):
            raise HubError(400, "LocalHub creates model repositories named <namespace>/<name> only")
        repo_id = f"{payload['organization']}/{payload['name']}"
        url = f"{self.endpoint}/{repo_id}"
        if repo_id in self._repos:  # create_repo(exist_ok=True) accepts a 409 and reads "url" from it
            return _json({"error": "You already created this model repo", "url": url}, 409)
        self._repos[repo_id] = _Repo(repo_id, payload.get("visibility") == "private", dict(self.initial))
        return _json({"url": url, "name": repo_id, "id": repo_id})

    def _api(self, method: str, repo: _Repo, rest: list[str], query: dict[str, list[str]], body: bytes) -> Response:
        if method == "GET" and (not rest or (len(rest) == 2 and rest[0] == "revision")):
            sha, files = repo.resolve(rest[1] if rest else "main")
            siblings = [{"rfilename": n, "size": len(files[n]), "blobId": git_sha1(files[n])} for n in sorted(files)]
            info = {"id": repo.id, "modelId": repo.id, "author": repo.id.split("/")[0], "sha": sha, "private": repo.private}
            return _json({**info, "gated": False, "disabled": False, "lastModified": repo.modified, "siblings": siblings})
        if len(rest) < 2:
            raise HubError(404, f"LocalHub has no route for {method} {rest}")
        sha, files = repo.resolve(rest[1])
        if method == "POST" and rest[0] == "preupload":  # all "regular": the bytes come base64-encoded in the commit
            paths = [entry["path"] for entry in json.loads(body)["files"]]
            regular = {"uploadMode": "regular", "shouldIgnore": False}
            return _json({"files": [{"path": p, "oid": git_sha1(files[p]) if p in files else None, **regular} for p in paths]})
        if method == "POST" and rest[0] == "commit":
            if rest[1] != "main" or query.get("create_pr"):
                raise HubError(400, "LocalHub commits to main only (no pull requests)")
            return self._commit(repo, body)
        if method == "GET" and rest[0] == "tree":
            recursive = query.get("recursive", ["false"])[0].lower() in ("true", "1")
            return self._tree(files, "/".join(rest[2:]).strip("/"), recursive)
        raise HubError(404, f"LocalHub has no route for {method} {rest}")

    def _commit(self, repo: _Repo, body: bytes) -> Response:
        header, *items = [json.loads(line) for line in body.splitlines() if line.strip()]
        if (parent := header["value"].get("parentCommit")) not in (None, repo.head):
            raise HubError(412, f"parentCommit {parent} is not the head of main ({repo.head})")
        files = dict(repo.history[repo.head])
        for item in items:
            key, value = item["key"], item["value"]
            if key == "file":
                encoded = value.get("encoding") == "base64"
                files[value["path"]] = base64.b64decode(value["content"]) if encoded else value["content"].encode()
            elif key == "deletedFile" and value["path"] in files:
                del files[value["path"]]
            elif key == "deletedFile":
                raise HubError(404, f"A file with this name doesn't exist: {value['path']}", "EntryNotFound")
            elif key == "deletedFolder":
                files = {name: data for name, data in files.items() if not name.startswith(value["path"].rstrip("/") + "/")}
            else:
                raise HubError(400, f"LocalHub takes no {key!r} commit operations (preupload never asks for LFS)")
        sha = repo.commit(files, header["value"]["summary"])
        return _json({"success": True, "commitOid": sha, "commitUrl": f"{self.endpoint}/{repo.id}/commit/{sha}"})

    @staticmethod
    def _tree(files: dict[str, bytes], prefix: str, recursive: bool) -> Response:
        entries: dict[str, dict[str, Any]] = {}
        for path, data in files.items():
            if prefix and not path.startswith(prefix + "/"):
                continue
            parts = path.split("/")
            start = len(prefix.split("/")) if prefix else 0
            for depth in range(start + 1, len(parts) if recursive else min(len(parts), start + 2)):
                folder = "/".join(parts[:depth])
                entries[folder] = {"type": "directory", "path": folder, "oid": hashlib.sha1(folder.encode()).hexdigest()}
            if recursive or len(parts) == start + 1:
                entries[path] = {"type": "file", "path": path, "size": len(data), "oid": git_sha1(data)}
        if prefix and not entries:
            raise HubError(404, f"{prefix} does not exist", "EntryNotFound")
        return _json([entries[key] for key in sorted(entries)])


class _Handler(BaseHTTPRequestHandler):
    hub: LocalHub

    def do_GET(self) -> None:
        body = self.rfile.read(int(self.headers.get("Content-Length") or 0))
        url = urlsplit(self.path)
        parts = [unquote(part) for part in url.path.strip("/").split("/")]
        try:
            answer = self.hub.route(self.command, parts, parse_qs(url.query), body)
        except HubError as error:
            answer = error.response
        except Exception as error:  # a bug or an odd request: 400, as the client would retry a 5xx with backoff
            answer = HubError(400, f"LocalHub failed: {error!r}").response
        status, payload, headers = answer
        self.send_response(status)
        for name, value in {**headers, "Content-Length": str(len(payload))}.items():
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(payload)

    do_HEAD = do_POST = do_GET

    def log_message(self, format: str, *args: Any) -> None:
        """Quiet: tests read :attr:`LocalHub.requests` instead."""
