"""Command-line arguments checked at the boundary, before any work: output locations that can be
written (nothing is created), recordings that exist, counts within their config key's bound,
seed lists, stage names. Each failure is one ``DrowsyError`` line naming the option."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ConfigError, DataError, DrowsyError


def _probe(directory: Path, path: Path, option: str) -> None:
    """Whether a file can be created in ``directory`` or, where it does not exist yet, in its
    nearest existing ancestor (nothing is created or left behind)."""
    import tempfile

    probe = Path(directory)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise DrowsyError(f"{option} {path}: cannot write there ({probe} is not a directory)")
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".drowsy-write-check-"):
            pass
    except OSError as exc:
        raise DrowsyError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None
    if probe != Path(directory) and not os.access(probe, os.W_OK | os.X_OK):
        raise DrowsyError(f"{option} {path}: cannot create its directory under {probe}")


def writable(path: Path, option: str) -> None:
    """An output file that can be written, checked before any work (nothing is created)."""
    path = Path(path)
    if path.is_dir():
        raise DrowsyError(f"{option} {path}: is a directory; give the file to write")
    _probe(path.parent, path, option)


def writable_dir(path: Path, option: str) -> None:
    """An output directory that can be created and written, checked before any work."""
    _probe(Path(path), Path(path), option)


def recording_path(path: Path) -> None:
    """An EDF/EDF+/BDF file, or a WFDB record (``.hea`` beside it), that exists and is readable."""
    if path.is_dir():
        raise DataError(
            f"{path}: is a directory; give one recording (an .edf/.bdf file or a WFDB record), "
            f"e.g. {path / '01M_1.edf'}"
        )
    if path.name.endswith("_annotations.edf"):
        rec = path.with_name(path.name.replace("_annotations.edf", ".edf"))
        raise DataError(
            f"{path}: is a DDDB annotation file (the button presses), not a recording; give {rec.name}, "
            "whose events are read from it"
        )
    base = path.with_suffix("") if path.suffix in (".hea", ".dat") else path
    candidates = [path] if path.suffix.lower() in (".edf", ".bdf") else [base.with_suffix(".hea")]
    if not any(c.is_file() for c in candidates):
        raise DataError(f"{path}: recording not found (expected an EDF/EDF+/BDF file or a WFDB record with its .hea)")
    for c in candidates:
        if c.is_file() and not os.access(c, os.R_OK):
            raise DataError(f"{c}: recording is not readable")


def count(value: int, option: str, key: str) -> int:
    """A count option within the bound of the config key it stands for (pipelines.checks)."""
    from .checks import SIZE_BOUNDS, size_bounds_lifted

    bound, what = SIZE_BOUNDS[key]
    if value < 1:
        raise ConfigError(f"{option} {value}: expected at least 1")
    if value > bound and not size_bounds_lifted():
        raise ConfigError(
            f"{option} {value}: expected at most {bound:g} ({what}, as {key}; --no-size-limits lifts this bound)"
        )
    return value


def seed_list(text: str) -> list[int]:
    """``--seeds 0,1,2``: distinct non-negative integers, or one clear error."""
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or not all(p.isdigit() for p in parts):
        raise ConfigError(f"--seeds {text!r}: expected comma-separated non-negative integers, e.g. 0,1,2")
    seeds = [int(p) for p in parts]
    if max(seeds) >= 2**32:
        raise ConfigError(f"--seeds {text!r}: a seed must be below 2**32")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds {text!r}: a seed is listed twice")
    return seeds


def known_stage(stage: str | None) -> None:
    """A stage argument names a declared stage (``pipelines/stages.py``), or one clear error."""
    from .stages import STAGES

    if stage is not None and stage not in STAGES:
        raise ConfigError(f"stage {stage!r}: no such stage (stages: {', '.join(STAGES)})")


def tensorboard_dir(option: Path | None, configured: str | None) -> Path | None:
    """``--tensorboard DIR``, else ``paths.tensorboard_dir``; the extra is checked before any work."""
    target = option if option is not None else configured
    if target is None:
        return None
    from .tensorboard import check_available

    check_available()
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise DrowsyError(f"--tensorboard {target}: exists and is not a directory")
    return target


def name_list(text: str, option: str, what: str) -> list[str]:
    """``--policies a,b``: the comma-separated names, or one clear error when none is given (an
    empty value must not fall back to the defaults and run them)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise ConfigError(f"{option} {text!r}: expected comma-separated {what}")
    return names


def given(text: str | None, option: str, what: str) -> str | None:
    """An option's value as given, refusing an empty one (which would otherwise mean "the default")."""
    if text is not None and not text.strip():
        raise ConfigError(f"{option} {text!r}: expected {what}")
    return text
