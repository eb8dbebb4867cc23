"""The SDK's exceptions: one base class and a few specific ones, each saying what to fix."""

from __future__ import annotations


class PigNavError(Exception):
    """Base class of every error raised on purpose by pignav_sdk."""


class ConfigError(PigNavError, ValueError):
    """A configuration value breaks a rule; the message states the rule."""


class InvalidInputError(PigNavError, ValueError):
    """An image or other input has the wrong type, shape, dtype or values."""


class CheckpointError(PigNavError):
    """A checkpoint cannot be found, read, verified or matched to the model."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """No checkpoint directory or bundled checkpoint of that name exists."""


class CheckpointFormatError(CheckpointError):
    """``config.json`` is malformed, has an unknown format version, or the weights are not safetensors."""


class CheckpointIntegrityError(CheckpointError):
    """The weights file is truncated, unreadable, or its sha256 differs from ``config.json``."""


class StateDictMismatchError(CheckpointError):
    """Tensors are missing, unexpected or mis-shaped with respect to the model."""

    def __init__(
        self,
        message: str,
        *,
        missing: list[str] | None = None,
        unexpected: list[str] | None = None,
        mismatched: list[str] | None = None,
    ) -> None:
        super().__init__(message)
        self.missing = missing or []
        self.unexpected = unexpected or []
        self.mismatched = mismatched or []


class TopoMapError(PigNavError):
    """A topological map cannot be built, read, saved or planned on (e.g. no path joins two nodes)."""
