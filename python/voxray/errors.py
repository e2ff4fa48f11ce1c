"""Errors voxray raises. Each message names the file (or argument) and the problem."""

from __future__ import annotations


class VoxrayError(Exception):
    """Base class of voxray's own errors."""


class LoadError(VoxrayError, ValueError):
    """A file could not be read as a volume. The message starts with the path."""

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class FormatError(LoadError):
    """The format of a path could not be recognised."""


class Cancelled(VoxrayError):
    """A render was stopped through its :class:`voxray.CancelToken` (or by Ctrl-C)."""
