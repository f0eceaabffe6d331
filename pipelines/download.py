"""``drowsy download``: fetch the DDDB from its public deposit, resumably and verified.

The file list (names, sizes, checksums) comes from the deposit's own API: Zenodo
record 8284057 first, the Dryad dataset as fallback. Each file is downloaded to
``<name>.part`` and resumed with an HTTP ``Range`` request after a dropped
connection; when complete it is checked against the published checksum and only
then renamed into place. A file whose checksum fails is moved to
``<dest>/quarantine/`` (the readers never look there) and reported.

The listing is untrusted input: before the first byte is written every remote name
must be a single, plain path component (``check_names``), the listed sizes must fit
the free disk space, a body longer than its listed size is cut off and quarantined,
and redirects go only to https (or stay on the same host), at most ``MAX_REDIRECTS``
hops.
"""

from __future__ import annotations

import hashlib
import http.client
import json
import re
import shutil
import socket
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import NetworkError
from .progress import Progress, ensure
from .settings import Settings

USER_AGENT = "drowsy-download/0.1 (+https://github.com; research use)"
MAX_REDIRECTS = 5
# Accepted and refused names, stated once: a remote name must be one path component of
# printable characters, not "." / "..", not a Windows device name (CON, PRN, AUX, NUL,
# COM1-9, LPT1-9, with or without an extension: refused so that a copy of the directory
# stays usable everywhere), and must not collide, after case folding, with our own
# ``quarantine`` directory, a ``.part`` file or another listed name.
RESERVED = re.compile(r"^(con|prn|aux|nul|com[1-9]|lpt[1-9])(\..*)?$", re.IGNORECASE)


def check_names(record: str, names: list[str]) -> None:
    """Refuse a listing with any name that could write outside ``dest`` or over our own files."""
    seen: set[str] = set()
    for name in names:
        why = None
        if not isinstance(name, str) or not name:
            why = "is empty"
        elif "/" in name or "\\" in name:
            why = "contains a path separator"
        elif name in (".", "..") or name.startswith(".."):
            why = "points outside the download directory"
        elif any(ord(c) < 32 or ord(c) == 127 for c in name):
            why = "contains a NUL or control character"
        elif re.match(r"^[A-Za-z]:", name):
            why = "is an absolute (drive) path"
        elif RESERVED.match(name):
            why = "is a reserved device name"
        elif name.casefold() == "quarantine" or name.casefold().endswith(".part"):
            why = "collides with drowsy's own quarantine/ or .part files"
        elif name.casefold() in seen:
            why = "is listed twice (after case folding)"
        if why:
            raise NetworkError(f"{record}: refusing the listing: remote file name {name!r} {why}; nothing was written")
        seen.add(name.casefold())


class _SafeRedirects(urllib.request.HTTPRedirectHandler):
    """Follow a redirect only to https, or to the same host and port (a local test server)."""

    max_redirections = MAX_REDIRECTS

    def redirect_request(self, req, fp, code, msg, headers, newurl):
        old, new = (
            urllib.parse.urlsplit(req.full_url),
            urllib.parse.urlsplit(urllib.parse.urljoin(req.full_url, newurl)),
        )
        if new.scheme != "https" and (new.scheme, new.netloc) != (old.scheme, old.netloc):
            raise NetworkError(
                f"{req.full_url}: refusing a redirect to {new.geturl()} (only https, or the same host, is followed)"
            )
        return super().redirect_request(req, fp, code, msg, headers, newurl)


_OPENER = urllib.request.build_opener(_SafeRedirects)


def _open(req: urllib.request.Request, timeout: float):
    try:
        return _OPENER.open(req, timeout=timeout)
    except urllib.error.HTTPError as exc:
        if exc.code in (301, 302, 303, 307, 308):
            raise NetworkError(f"{req.full_url}: more than {MAX_REDIRECTS} redirects") from None
        raise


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
    with _open(req, timeout) as resp:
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
            out.append(
                RemoteFile(
                    f["path"],
                    urllib.parse.urljoin(api_url, f["_links"]["stash:download"]["href"]),
                    f.get("size"),
                    _algo(f.get("digestType", "md5")),
                    f.get("digest", ""),
                )
            )
        nxt = page.get("_links", {}).get("next", {}).get("href")
        files_url = urllib.parse.urljoin(api_url, nxt) if nxt else None
    if not out:
        raise NetworkError(f"{api_url}: dataset lists no downloadable files")
    return sorted(out, key=lambda r: r.name)


def list_remote(cfg: Settings) -> tuple[str, list[RemoteFile]]:
    d = cfg.download
    errors = []
    for source, fn, url in (("zenodo", zenodo_files, d.zenodo_api), ("dryad", dryad_files, d.dryad_api)):
        try:
            return source, fn(url, d.timeout_s)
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


class TooLong(Exception):
    """The server sent more bytes than the listing said the file has."""


def _fetch(remote: RemoteFile, part: Path, cfg: Settings, advance, urls: dict | None = None) -> None:
    """Download ``remote`` into ``part``, resuming from its current size; never past its listed size."""
    d = cfg.download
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
            with _open(req, d.timeout_s) as resp:
                if urls is not None:
                    urls[remote.name] = resp.geturl()
                mode = "ab"
                if have and resp.status != 206:  # server ignored Range: start over
                    mode, have = "wb", 0
                with open(part, mode) as out:
                    while block := resp.read(d.chunk_bytes):
                        if remote.size is not None and have + len(block) > remote.size:
                            out.write(block[: remote.size - have])
                            raise TooLong
                        out.write(block)
                        have += len(block)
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
            if attempts > d.retries:
                raise NetworkError(
                    f"{remote.name}: download failed after {attempts} attempts ({exc}); "
                    "rerun `drowsy download` to resume"
                ) from None


def download(dest: str | Path, cfg: Settings, progress: Progress | None = None) -> dict:
    """Fetch every file of the deposit into ``dest``; returns a report.

    Files already present with the right checksum are skipped; a partial
    ``.part`` file is resumed; a file whose checksum fails is quarantined.
    """
    progress = ensure(progress)
    dest = Path(dest)
    source, remote = list_remote(cfg)
    record = cfg.download["zenodo_api" if source == "zenodo" else "dryad_api"]
    check_names(record, [f.name for f in remote])
    needed = sum(max((f.size or 0) - _present(dest, f), 0) for f in remote)
    free = shutil.disk_usage(_existing_parent(dest)).free
    if needed > free:
        raise NetworkError(
            f"{dest}: the deposit needs {needed / 1e6:.1f} MB more and only {free / 1e6:.1f} MB are "
            "free; free some space or choose another --dest"
        )
    dest.mkdir(parents=True, exist_ok=True)
    quarantine = dest / "quarantine"
    report: dict[str, Any] = {
        "source": source,
        "files": len(remote),
        "downloaded": [],
        "skipped": [],
        "quarantined": [],
        "bytes": 0,
        "final_urls": {},
    }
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

            try:
                _fetch(f, part, cfg, counted, report["final_urls"])
            except TooLong:
                quarantine.mkdir(exist_ok=True)
                shutil.move(str(part), quarantine / f.name)
                raise NetworkError(
                    f"{f.url}: the server sent more than the listed {f.size} bytes of {f.name}; "
                    f"stopped and quarantined in {quarantine}"
                ) from None
        if file_digest(part, f.algorithm) != f.checksum:
            quarantine.mkdir(exist_ok=True)
            shutil.move(str(part), quarantine / f.name)
            report["quarantined"].append(f.name)
            progress.message(f"download: {f.name} failed its {f.algorithm} checksum; quarantined in {quarantine}")
            continue
        part.rename(target)
        report["downloaded"].append(f.name)
    return report


def _present(dest: Path, f: RemoteFile) -> int:
    """Bytes of ``f`` already on disk (a finished file or its ``.part``)."""
    for p in (dest / f.name, dest / f"{f.name}.part"):
        if p.is_file():
            return p.stat().st_size
    return 0


def _existing_parent(path: Path) -> Path:
    path = path.resolve()
    while not path.exists():
        path = path.parent
    return path
