"""``python -m drowsycli.main``, recording what the stages of one command read.

The end-to-end chain (``tests/test_end_to_end.py``) runs every command through this script, so
that the cache-key checks of ``tests/test_stages.py`` read the same whole-CLI runs instead of a
chain of their own. Per process it records every ``(stage, dotted config key)`` read inside a
stage function (``pipelines.reads.TrackedConfig``) and how many times each file was hashed, and
writes them at exit to ``$DROWSY_READS_DIR/<pid>.json``. The command itself runs unchanged:
its config is the one the CLI made, seen through a recorder.

    DROWSY_READS_DIR=DIR python tests/recorded_cli.py --config P extract
"""

from __future__ import annotations

import atexit
import json
import os
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import drowsycli.app as app  # noqa: E402
import pipelines.cache as cache  # noqa: E402
from pipelines.reads import TrackedConfig  # noqa: E402

READS: set = set()
HASHED: Counter = Counter()
_hash = cache.file_sha256
_config = app.State.config
_tracked: dict[int, tuple] = {}


def _counting_hash(path, *a, **k):
    HASHED[str(path)] += 1
    return _hash(path, *a, **k)


def _recorded_config(self, overrides=None):
    cfg = _config(self, overrides)
    # one recorder per config object (kept alive beside it, so that its id is not reused): a
    # command that asks twice gets the same object back
    if id(cfg) not in _tracked:
        _tracked[id(cfg)] = (cfg, TrackedConfig(cfg, READS))
    return _tracked[id(cfg)][1]


def _dump() -> None:
    out = Path(os.environ["DROWSY_READS_DIR"])
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{os.getpid()}.json").write_text(
        json.dumps({"argv": sys.argv[1:], "reads": sorted(READS), "hashed": dict(HASHED)})
    )


cache.file_sha256 = _counting_hash
app.State.config = _recorded_config  # type: ignore[method-assign]
atexit.register(_dump)

if __name__ == "__main__":
    sys.argv[0] = "drowsy"
    from drowsycli.main import run

    run()
