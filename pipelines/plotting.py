"""One plotting entry point: matplotlib's non-interactive backend, chosen once, only here."""

from __future__ import annotations

_PLT = None


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (files only; no display needed)."""
    global _PLT
    if _PLT is None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        _PLT = plt
    return _PLT
