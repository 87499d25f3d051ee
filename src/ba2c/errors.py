"""The errors that are a user's mistake, not a bug.

Everything ba2c raises because of what it was given (a bad value, a missing or damaged
file, an unknown environment, a run another process holds, a missing optional library) is
a :class:`UsageError`: the ``ba2c`` command prints its message as one line naming the
problem and the fix (exit code 2). Any other exception, a ``ValueError`` included, is a
bug: the command writes its traceback to a log file (exit code 1).

:class:`UsageError` is a ``ValueError``, so code that catches ``ValueError`` keeps
working; its variants for missing files, existing runs, missing libraries and unreachable
clusters are also the built-in exceptions of those kinds. Standard library only: every
module of ba2c may import it.
"""

from __future__ import annotations


class UsageError(ValueError):
    """A mistake in what ba2c was given; the message names the problem and the fix."""


class MissingFileError(UsageError, FileNotFoundError):
    """A file or folder the user named (or one a command needs in it) does not exist."""


class ExistingRunError(UsageError, FileExistsError):
    """The run or file would replace one that exists (and must not be replaced)."""


class MissingDependencyError(UsageError, ImportError):
    """An optional library the chosen feature needs is not installed."""


class UnreachableError(UsageError, ConnectionError):
    """A service the user named (a Ray cluster) does not answer."""


class RunBusyError(UsageError):
    """Another process is writing the run (it holds the run's lock)."""


class DamagedRunError(UsageError):
    """A file of a run folder (or a run record) cannot be read; the message names it."""
