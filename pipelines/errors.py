"""Errors the CLI turns into one clear line (no traceback unless ``--debug``)."""


class DrowsyError(Exception):
    """A user-facing failure: bad input, a missing file, an invalid option.

    The message must name the file or option at fault and say what was expected.
    """


class ConfigError(DrowsyError):
    """An invalid configuration value or an unknown key."""


class DataError(DrowsyError):
    """A recording, annotation file or data directory that cannot be used."""


class CacheError(DrowsyError):
    """A damaged or inconsistent artefact."""


class NetworkError(DrowsyError):
    """A download that cannot proceed (no network, bad server answer)."""
