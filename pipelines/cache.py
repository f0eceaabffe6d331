"""On-disk artefact cache: ``<root>/<stage>/<key>/`` published atomically.

Every stage output is a directory holding its data files, ``summary.json`` (the
stage's headline figures) and ``manifest.json`` (stage, key, params, inputs,
creation time, seconds taken, library versions and the size and SHA-256 of every
file). The key hashes the stage name, its resolved parameters, the keys of its
inputs and the package version, so a changed parameter gives a new directory.

Why it is safe:

* A build writes into a hidden temporary directory beside the final one (same
  filesystem) and is renamed into place only when complete, so a process killed
  at any point leaves nothing that a later run takes as valid.
* A per-key ``flock`` serialises two processes building the same artefact; the
  second one waits, then finds the first one's result and uses it.
* Loading re-checks every file against the manifest; a damaged artefact is
  reported, moved aside and rebuilt, never used.
* Data are stored as ``.npy`` (loaded with ``allow_pickle=False``), CSV and JSON;
  nothing is unpickled.
"""

from __future__ import annotations

import builtins
import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, stages
from .config import digest
from .errors import CacheError
from .locks import build_lock, discard, fsync_dir, lock_is_held, move_aside, sweep_stale
from .progress import Progress, ensure

MANIFEST = "manifest.json"
SUMMARY = "summary.json"


def file_sha256(path: Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's content."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _stat_id(path: Path) -> tuple[int, int, int, int]:
    st = path.stat()
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


_CONTENT_HASHES: dict[tuple[str, tuple[int, int, int, int]], str] = {}


def content_sha256(path: Path) -> str:
    """``file_sha256`` remembered for the life of the process, keyed by the file's identity and
    its size and modification time: a recording is read once per run however many stages hash
    it, and a file rewritten in place (new mtime or size) is read again."""
    path = Path(path)
    ident = (str(path.resolve()), _stat_id(path))
    if ident not in _CONTENT_HASHES:
        _CONTENT_HASHES[ident] = file_sha256(path)
    return _CONTENT_HASHES[ident]


COMMAND: str | None = None  # the command line that builds in this process (set by the CLI)


class MissingStage(Exception):
    """Raised by a store in ``plan_only`` mode at the first artefact that would be built."""

    def __init__(self, stage: str, key: str, count: int = 1):
        super().__init__(stage, key, count)  # args: picklable across worker processes
        self.stage, self.key, self.count = stage, key, count

    def __str__(self) -> str:
        return f"{self.stage}/{self.key} is not cached"


def write_json(path: Path, obj: Any) -> None:
    """Deterministic JSON (sorted keys, fixed separators) so reruns are byte-identical."""
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    from .settings import Section

    if isinstance(obj, Section):
        return obj.to_dict()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


@dataclass(frozen=True)
class Artifact:
    """A published, verified artefact directory."""

    stage: str
    key: str
    path: Path
    manifest: dict
    cached: bool = False

    @property
    def summary(self) -> dict:
        return json.loads((self.path / SUMMARY).read_text())

    def file(self, name: str) -> Path:
        if name not in self.manifest["files"]:
            raise CacheError(f"{self.path}: artefact has no file '{name}'")
        return self.path / name

    def array(self, name: str) -> np.ndarray:
        """Load a ``.npy`` member; never unpickles."""
        return np.load(self.file(name), allow_pickle=False)


class ArtifactStore:
    """The artefact root (``--artifacts``, default ``artifacts/``)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root).resolve()
        # the per-process resolver: artefacts verified (or built) by this store, with the stat
        # identity of their files at that moment; a later request for the same key returns the
        # artefact without re-hashing while no file has changed since
        self._resolved: dict[tuple[str, str], tuple[Artifact, tuple]] = {}
        # plan_only: resolve cached artefacts but raise MissingStage instead of building (what
        # a command will build is announced before it starts, and --no-upstream refuses it)
        self.plan_only = False

    def _remember(self, art: Artifact) -> Artifact:
        self._resolved[(art.stage, art.key)] = (art, self._stats(art.path))
        return art

    @staticmethod
    def _stats(path: Path) -> tuple:
        try:
            return tuple((p.name, _stat_id(p)) for p in sorted(path.iterdir()) if p.is_file())
        except OSError:
            return ()

    def resolved(self, stage: str, key: str) -> Artifact | None:
        """The artefact this process already resolved under ``key``, if its files are unchanged."""
        entry = self._resolved.get((stage, key))
        if entry is None:
            return None
        art, stats = entry
        if stats and self._stats(art.path) == stats:
            return dataclasses.replace(art, cached=True)
        del self._resolved[(stage, key)]
        return None

    def lookup(self, stage: str, key: str, progress: Progress | None = None) -> tuple[Artifact | None, bool]:
        """``(artefact or None, newly resolved)`` for stages that check several keys before
        building (hrv, cv): what this process resolved already is not announced twice."""
        known = self.resolved(stage, key)
        if known is not None:
            return known, False
        hit = self.load(stage, key, progress)
        return hit, hit is not None

    def plan_check(self, stage: str, pending: list) -> None:
        """Stages that compute before ``publish`` (hrv, cv) stop here when planning."""
        if self.plan_only and pending:
            raise MissingStage(stage, str(pending[0]), count=len(pending))

    # -- keys and paths -------------------------------------------------------
    def key(self, stage: str, params: dict, inputs: dict[str, str]) -> str:
        """The artefact's identity: its parameters, its inputs' keys and, for a declared stage, the
        fingerprint of its code and the versions of the libraries it computes with."""
        from .stages import STAGES, fingerprint, libraries

        code = {"code": fingerprint(stage), "libraries": libraries(stage)} if stage in STAGES else {}
        return digest({"stage": stage, "params": params, "inputs": inputs, "version": __version__, **code})

    def path(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def has(self, stage: str, params: dict, inputs: dict[str, str] | None = None) -> bool:
        """Whether the artefact of these params exists (its manifest; no re-hashing)."""
        return (self.path(stage, self.key(stage, params, inputs or {})) / MANIFEST).is_file()

    # -- verification ---------------------------------------------------------
    def verify(self, path: Path) -> str | None:
        """Return ``None`` if the artefact at ``path`` is complete, else what is wrong."""
        try:
            manifest = json.loads((path / MANIFEST).read_text())
            files = manifest["files"]
        except (OSError, ValueError, KeyError, TypeError):
            manifest, files = {}, {}
        problem = _first_missing(path, manifest, files)  # the cheap checks first: presence and sizes
        if problem is not None:
            return problem
        for name, meta in files.items():
            if file_sha256(path / name) != meta["sha256"]:
                return f"file '{name}' does not match its checksum"
        return None

    def load(self, stage: str, key: str, progress: Progress | None = None) -> Artifact | None:
        """The verified artefact, or ``None`` if absent. A damaged one is reported and removed."""
        known = self.resolved(stage, key)
        if known is not None:
            return known
        path = self.path(stage, key)
        if not path.exists():
            return None
        problem = self.verify(path)
        if problem is not None:
            if self.plan_only:  # planning (--no-upstream, "what will be built") never touches it
                ensure(progress).message(f"artefact {stage}/{key} is damaged ({problem}); left as it is")
                return None
            aside = move_aside(self.root / stage, path)
            ensure(progress).message(
                f"artefact {stage}/{key} is damaged ({problem}); moved aside to {aside}; recomputing"
            )
            return None
        return self._remember(Artifact(stage, key, path, json.loads((path / MANIFEST).read_text()), cached=True))

    def load_path(self, path: str | Path, stage: str) -> Artifact:
        """A verified artefact from its directory (``--detector DIR``); refuses a damaged one or another stage's."""
        path = Path(path)
        problem = self.verify(path)
        if problem is not None:
            raise CacheError(f"{path}: not a valid {stage} artefact ({problem})")
        manifest = json.loads((path / MANIFEST).read_text())
        if manifest.get("stage") != stage:
            raise CacheError(f"{path}: a {manifest.get('stage')!r} artefact, expected {stage!r}")
        made_by = str(manifest.get("versions", {}).get("drowsy", "unknown"))
        if made_by.split(".")[:2] != __version__.split(".")[:2]:
            # a named artefact bypasses the key (which covers the version): the file formats of
            # another minor release are not promised to be readable
            raise CacheError(
                f"{path}: {stage} artefact written by drowsy {made_by}; this is drowsy {__version__} "
                "(rebuild it with this version)"
            )
        return Artifact(stage, path.name, path, manifest, cached=True)

    def latest(self, stage: str) -> Artifact | None:
        """The most recently created valid artefact of ``stage`` (for reports and ``detect``)."""
        best = None
        for row in self.list(stage):
            if row["valid"] and (best is None or row["created"] > best["created"]):
                best = row
        return self.load(stage, best["key"]) if best else None

    # -- publishing -----------------------------------------------------------
    @contextmanager
    def lock(self, stage: str, key: str, progress: Progress | None = None) -> Iterator[None]:
        lock_dir = self.root / stage
        lock_dir.mkdir(parents=True, exist_ok=True)
        with build_lock(lock_dir / f".{key}.lock", f"{stage}/{key}", progress):
            yield

    def publish(
        self,
        stage: str,
        params: dict,
        inputs: dict[str, str],
        build: Callable[[Path], dict],
        *,
        force: bool = False,
        progress: Progress | None = None,
        started: float | None = None,
    ) -> Artifact:
        """Return the cached artefact or build it atomically.

        ``build(tmpdir)`` writes the stage's files into ``tmpdir`` and returns the
        summary dictionary. It runs only on a miss (or with ``force``). ``started``
        (a ``time.perf_counter()`` value) dates work done before ``build`` was called,
        so the manifest's ``seconds`` covers it.
        """
        progress = ensure(progress)
        key = self.key(stage, params, inputs)
        if not force:
            known = self.resolved(stage, key)
            if known is not None:  # resolved earlier in this run: said once already, not re-hashed
                return known
            hit = self.load(stage, key, progress)
            if hit is not None:
                progress.message(f"{stage}: cache hit {hit.path} (nothing recomputed)")
                return hit
        if self.plan_only:
            raise MissingStage(stage, key)
        with self.lock(stage, key, progress):
            if not force:  # another process may have published it while we waited
                hit = self.load(stage, key, progress)
                if hit is not None:
                    progress.message(f"{stage}: cache hit {hit.path} (built by another process)")
                    return hit
            sweep_stale(self.root / stage)
            tmp = self._tmpdir(stage, key)
            try:
                t0 = started if started is not None else time.perf_counter()
                summary = build(tmp)
                art = self._commit(stage, key, params, inputs, tmp, summary, time.perf_counter() - t0)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        progress.message(f"{stage}: built {art.path} in {art.manifest['seconds']:.1f} s")
        return self._remember(art)

    def publish_many(
        self,
        stage: str,
        entries: list[tuple[dict, dict[str, str]]],
        build: Callable[[list[int], list[Path]], list[dict]],
        *,
        force: bool = False,
        progress: Progress | None = None,
    ) -> list[Artifact]:
        """``publish`` for artefacts that one computation makes together (seeds trained as one
        batch): ``entries`` are ``(params, inputs)``; ``build(indices, tmpdirs)`` gets the indices of the
        entries still missing (every entry with ``force``) and one directory for each, and
        returns their summaries.
        The build locks of all missing keys are held (in key order: no deadlock between two
        batches that overlap) until every artefact is renamed into place; each manifest's
        ``seconds`` is the whole computation's."""
        progress = ensure(progress)
        keys = [self.key(stage, p, i) for p, i in entries]
        found: dict[int, Artifact] = {}
        if not force:
            for n, key in enumerate(keys):
                known = self.resolved(stage, key)
                if known is not None:  # said once already in this run
                    found[n] = known
                    continue
                hit = self.load(stage, key, progress)
                if hit is not None:
                    progress.message(f"{stage}: cache hit {hit.path} (nothing recomputed)")
                    found[n] = hit
        missing = [n for n in range(len(keys)) if n not in found]
        if missing and self.plan_only:
            raise MissingStage(stage, keys[missing[0]], count=len(missing))
        with contextlib.ExitStack() as locks:
            for key in sorted({keys[n] for n in missing}):
                locks.enter_context(self.lock(stage, key, progress))
            if not force:  # another process may have published some while we waited
                for n in list(missing):
                    hit = self.load(stage, keys[n], progress)
                    if hit is not None:
                        found[n] = hit
                        missing.remove(n)
            if missing:
                sweep_stale(self.root / stage)
                tmps = [self._tmpdir(stage, keys[n]) for n in missing]
                try:
                    t0 = time.perf_counter()
                    summaries = build(list(missing), tmps)
                    seconds = time.perf_counter() - t0
                    for n, tmp, summary in zip(missing, tmps, summaries):
                        art = self._commit(stage, keys[n], *entries[n], tmp, summary, seconds)
                        progress.message(f"{stage}: built {art.path} ({len(missing)} together in {seconds:.1f} s)")
                        found[n] = self._remember(art)
                except BaseException:
                    for tmp in tmps:
                        shutil.rmtree(tmp, ignore_errors=True)
                    raise
        return [found[n] for n in range(len(keys))]

    def _tmpdir(self, stage: str, key: str) -> Path:
        tmp = self.path(stage, key).parent / f".tmp-{key}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir(parents=True)
        return tmp

    def _commit(
        self, stage: str, key: str, params: dict, inputs: dict, tmp: Path, summary: dict, seconds: float
    ) -> Artifact:
        """Seal ``tmp`` (summary, manifest with checksums) and rename it to the artefact's path."""
        final = self.path(stage, key)
        # wall-clock figures are not data: a "_profile" entry goes to the manifest, not the summary
        profile = summary.pop("_profile", None)
        write_json(tmp / SUMMARY, summary)
        files = {
            p.name: {"size": p.stat().st_size, "sha256": file_sha256(p)} for p in sorted(tmp.iterdir()) if p.is_file()
        }
        manifest = {
            "stage": stage,
            "key": key,
            "params": params,
            "inputs": inputs,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "seconds": round(seconds, 3),
            "versions": stages.library_versions(),
            "command": COMMAND,  # what the user ran (the report credits it)
            "files": files,
        }
        if profile is not None:
            manifest["profile"] = profile
        write_json(tmp / MANIFEST, manifest)
        fsync_dir(tmp)
        if final.exists():
            discard(final)
        os.rename(tmp, final)
        fsync_dir(final.parent)
        return Artifact(stage, key, final, manifest, cached=False)

    # -- listing and clearing -------------------------------------------------
    def stages(self) -> list[str]:
        return sorted(p.name for p in self.root.iterdir() if p.is_dir()) if self.root.exists() else []

    def list(self, stage: str | None = None, *, verify: bool = False) -> list[dict]:
        """Every artefact from its manifest. ``valid`` checks that each listed file exists with its
        size (cheap); ``verify=True`` also re-hashes every file (``drowsy cache verify``)."""
        rows: list[dict] = []
        if not self.root.exists():
            return rows
        stages = [self.root / stage] if stage else [self.root / s for s in self.stages()]
        for stage_dir in stages:
            if not stage_dir.is_dir():
                continue
            for art in sorted(p for p in stage_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
                try:
                    manifest = json.loads((art / MANIFEST).read_text())
                    files = manifest["files"]
                except (OSError, ValueError, KeyError, TypeError):
                    manifest, files = {}, {}
                missing = _first_missing(art, manifest, files)
                present = missing is None
                problem = self.verify(art) if verify and present else missing
                rows.append(
                    {
                        "stage": stage_dir.name,
                        "key": art.name,
                        "size": sum(m["size"] for m in files.values()) if files else 0,
                        "created": manifest.get("created", "?"),
                        "params_digest": digest(manifest.get("params")) if manifest else "?",
                        "valid": problem is None,
                        "problem": problem,
                        "path": art,
                    }
                )
        return rows

    def _build_is_live(self, stage: str, key: str) -> bool:
        """Whether a process holds ``key``'s build lock right now (a training run writing its
        checkpoints, a stage building)."""
        return lock_is_held(self.root / stage / f".{key}.lock")

    def checkpoints(self, stage: str | None = None) -> builtins.list[dict]:
        """Checkpoint directories (interrupted or running training runs): stage, key, size, live."""
        rows = []
        for name in [stage] if stage else self.stages():
            base = self.root / name / ".checkpoints"
            for d in sorted(base.iterdir()) if base.is_dir() else []:
                size = sum(p.stat().st_size for p in d.rglob("*") if p.is_file())
                rows.append({"stage": name, "key": d.name, "size": size, "live": self._build_is_live(name, d.name)})
        return rows

    def clear(self, stage: str | None = None) -> int:
        """Delete every artefact (of one stage) and its checkpoints; returns how many artefacts were
        removed. Builds in progress in live processes (``.tmp-<key>-<pid>-…``) are left alone."""
        if stage is not None and stage not in self.stages():
            known = ", ".join(self.stages()) or "none yet"
            raise CacheError(f"cache clear: no stage {stage!r} in {self.root} (stages: {known})")
        rows = self.list(stage)
        for row in rows:
            discard(row["path"])
        self._resolved = {k: v for k, v in self._resolved.items() if stage is not None and k[0] != stage}
        for name in [stage] if stage else self.stages():
            sweep_stale(self.root / name)
            for ck in self.checkpoints(name):
                if not ck["live"]:  # a running training run keeps its checkpoints
                    shutil.rmtree(self.root / name / ".checkpoints" / ck["key"], ignore_errors=True)
            base = self.root / name / ".checkpoints"
            if base.is_dir() and not any(base.iterdir()):
                base.rmdir()
        return len(rows)


def _first_missing(art: Path, manifest: dict, files: dict) -> str | None:
    """What makes an artefact incomplete, cheaply (no hashing): which file, and how."""
    if not manifest:
        return "manifest.json is missing or unreadable"
    for name, meta in files.items():
        member = art / name
        if not member.is_file():
            return f"file '{name}' is missing"
        size = member.stat().st_size
        if size != meta["size"]:
            return f"file '{name}' has {size} bytes, its manifest says {meta['size']}"
    return None
