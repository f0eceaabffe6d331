"""``drowsy download``: fetch the DDDB from its public deposit, resumably and verified.

The file list (names, sizes, checksums) comes from the deposit's own API: Zenodo
record 8284057 first, the Dryad dataset as fallback. Each file is downloaded to
``<name>.part`` and resumed with an HTTP ``Range`` request after a dropped
connection; when complete it is checked against the published checksum and only
then renamed into place. A file whose checksum fails is moved to
``<dest>/quarantine/`` (the readers never look there) and reported.
"""

from __future__ import annotations

import hashlib
import http.client
import json
import shutil
import socket
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from .errors import NetworkError
from .progress import Progress, ensure

USER_AGENT = "drowsy-download/0.1 (+https://github.com; research use)"
TRANSIENT = (urllib.error.URLError, http.client.HTTPException, ConnectionError, socket.timeout, TimeoutError)


@dataclass(frozen=True)
class RemoteFile:
    name: str
    url: str
    size: int | None
    algorithm: str  # hashlib name: md5, sha256
    checksum: str


def _get_json(url: str, timeout: float) -> dict:
    req = urllib.request.Request(url, headers={"User-Agent": USER_AGENT, "Accept": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout) as resp:
        return json.loads(resp.read().decode())


def _algo(name: str) -> str:
    name = name.lower().replace("-", "")
    if name not in ("md5", "sha1", "sha256", "sha512"):
        raise NetworkError(f"deposit publishes an unsupported checksum type '{name}'")
    return name


def zenodo_files(api_url: str, timeout: float) -> list[RemoteFile]:
    """Files of a Zenodo record (``/api/records/<id>``), both legacy and InvenioRDM shapes."""
    record = _get_json(api_url, timeout)
    entries = record.get("files", [])
    if isinstance(entries, dict):
        entries = entries.get("entries", [])
        entries = list(entries.values()) if isinstance(entries, dict) else entries
    out = []
    for f in entries:
        name = f.get("key") or f.get("filename")
        links = f.get("links", {})
        url = links.get("content") or links.get("self") or links.get("download")
        algo, _, value = str(f.get("checksum", "")).partition(":")
        if not (name and url and value):
            continue
        out.append(RemoteFile(name, urllib.parse.urljoin(api_url, url), f.get("size"), _algo(algo), value))
    if not out:
        raise NetworkError(f"{api_url}: record lists no downloadable files")
    return sorted(out, key=lambda r: r.name)


def dryad_files(api_url: str, timeout: float) -> list[RemoteFile]:
    """Files of the latest version of a Dryad dataset (``/api/v2/datasets/<doi>``)."""
    dataset = _get_json(api_url, timeout)
    version_url = urllib.parse.urljoin(api_url, dataset["_links"]["stash:version"]["href"])
    version = _get_json(version_url, timeout)
    files_url = urllib.parse.urljoin(api_url, version["_links"]["stash:files"]["href"])
    out = []
    while files_url:
        page = _get_json(files_url, timeout)
        for f in page.get("_embedded", {}).get("stash:files", []):
            out.append(RemoteFile(
                f["path"], urllib.parse.urljoin(api_url, f["_links"]["stash:download"]["href"]),
                f.get("size"), _algo(f.get("digestType", "md5")), f.get("digest", "")))
        nxt = page.get("_links", {}).get("next", {}).get("href")
        files_url = urllib.parse.urljoin(api_url, nxt) if nxt else None
    if not out:
        raise NetworkError(f"{api_url}: dataset lists no downloadable files")
    return sorted(out, key=lambda r: r.name)


def list_remote(cfg: dict) -> tuple[str, list[RemoteFile]]:
    d = cfg["download"]
    errors = []
    for source, fn, url in (("zenodo", zenodo_files, d["zenodo_api"]), ("dryad", dryad_files, d["dryad_api"])):
        try:
            return source, fn(url, d["timeout_s"])
        except (*TRANSIENT, ValueError, KeyError) as exc:
            errors.append(f"{source}: {getattr(exc, 'reason', exc)}")
    raise NetworkError(
        "cannot list the DDDB deposit (" + "; ".join(errors) + "). Offline? "
        "Run `drowsy synth` for a synthetic cohort shaped like DDDB."
    )


def file_digest(path: Path, algorithm: str) -> str:
    h = hashlib.new(algorithm)
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
    return h.hexdigest()


def _fetch(remote: RemoteFile, part: Path, cfg: dict, advance) -> None:
    """Download ``remote`` into ``part``, resuming from its current size."""
    d = cfg["download"]
    attempts = 0
    while True:
        have = part.stat().st_size if part.exists() else 0
        if remote.size is not None and have >= remote.size:
            return
        headers = {"User-Agent": USER_AGENT}
        if have:
            headers["Range"] = f"bytes={have}-"
        try:
            req = urllib.request.Request(remote.url, headers=headers)
            with urllib.request.urlopen(req, timeout=d["timeout_s"]) as resp:
                mode = "ab"
                if have and resp.status != 206:  # server ignored Range: start over
                    mode, have = "wb", 0
                with open(part, mode) as out:
                    while block := resp.read(d["chunk_bytes"]):
                        out.write(block)
                        advance(len(block))
            if remote.size is None or part.stat().st_size >= remote.size:
                return
            raise ConnectionError("connection closed before the end of the file")
        except urllib.error.HTTPError as exc:
            if exc.code == 416 and have:  # range beyond the end: the part is complete or bad
                return
            raise NetworkError(f"{remote.url}: server answered HTTP {exc.code}") from None
        except TRANSIENT as exc:
            attempts += 1
            if attempts > d["retries"]:
                raise NetworkError(f"{remote.name}: download failed after {attempts} attempts ({exc}); "
                                   "rerun `drowsy download` to resume") from None


def download(dest: str | Path, cfg: dict, progress: Progress | None = None) -> dict:
    """Fetch every file of the deposit into ``dest``; returns a report.

    Files already present with the right checksum are skipped; a partial
    ``.part`` file is resumed; a file whose checksum fails is quarantined.
    """
    progress = ensure(progress)
    dest = Path(dest)
    source, remote = list_remote(cfg)
    dest.mkdir(parents=True, exist_ok=True)
    quarantine = dest / "quarantine"
    report = {"source": source, "files": len(remote), "downloaded": [], "skipped": [], "quarantined": [],
              "bytes": 0}
    for f in remote:
        target = dest / f.name
        if target.is_file():
            if file_digest(target, f.algorithm) == f.checksum:
                report["skipped"].append(f.name)
                continue
            quarantine.mkdir(exist_ok=True)
            shutil.move(str(target), quarantine / f.name)
            progress.message(f"download: {target} failed its checksum; moved to {quarantine} and fetching again")
        part = dest / f"{f.name}.part"
        have = part.stat().st_size if part.exists() else 0
        total = f.size if f.size is not None else 0
        with progress.task(f"download {f.name}", total=max(total - have, 1)) as advance:
            def counted(n: int) -> None:
                report["bytes"] += n
                advance(n)

            _fetch(f, part, cfg, counted)
        if file_digest(part, f.algorithm) != f.checksum:
            quarantine.mkdir(exist_ok=True)
            shutil.move(str(part), quarantine / f.name)
            report["quarantined"].append(f.name)
            progress.message(f"download: {f.name} failed its {f.algorithm} checksum; quarantined in {quarantine}")
            continue
        part.rename(target)
        report["downloaded"].append(f.name)
    return report
