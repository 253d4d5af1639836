"""Exceptions raised by the library.

Library code raises these and never prints or exits; the CLI turns them into one red line
and exit code 2. Every message says what is wrong, which file, and what to do about it.
"""

from __future__ import annotations


class FrogError(Exception):
    """Base class of every error frog reports to a user as one line."""


class ConfigError(FrogError):
    """A configuration file, key or value is invalid."""


class DataError(FrogError):
    """Input data is missing, unreadable or of the wrong shape."""


class ArtefactError(FrogError):
    """An artefact file is missing, foreign, truncated or of an unsupported version."""


class OutputExistsError(FrogError):
    """An output exists and ``--force`` was not given."""


class NotFittedError(FrogError, ValueError):
    """A model was used before ``fit`` or ``load``."""
