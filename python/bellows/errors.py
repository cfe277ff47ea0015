"""The exceptions Bellows raises. Each carries the message the CLI prints for the same
error (what was wrong, where, what to do), without the CLI's ``error:`` prefix.

Catch :class:`BellowsError` for all of them, or one of its kinds:

- :class:`SignalNotFoundError` (also a ``LookupError``): the recording or table has
  no such signal, column, message or bus; the message lists what it has.
- :class:`RecordingError`: a recording, log or table cannot be read (not MCAP, cut
  short before its index, malformed lines).
- :class:`DataError` (also a ``ValueError``): the signal cannot be analysed as asked
  (a gap, NaN, a unit that is not an acceleration, too short a record).
- :class:`UsageError` (also a ``ValueError``): the arguments do not make sense
  together.
- :class:`FileError` (also an ``OSError``): a file could not be read or written
  (missing, no permission, disk full).
"""

from __future__ import annotations


class BellowsError(Exception):
    """Any error Bellows reports."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class SignalNotFoundError(BellowsError, LookupError):
    """A signal, column, message or bus the input does not have."""


class RecordingError(BellowsError):
    """A recording, log or table that cannot be read."""


class DataError(BellowsError, ValueError):
    """A signal that cannot be analysed as asked."""


class UsageError(BellowsError, ValueError):
    """Arguments that do not make sense together."""


class FileError(BellowsError, OSError):
    """A file that could not be read or written."""


class BellowsWarning(UserWarning):
    """Something to be careful about in a result (a damaged recording read up to where
    it is readable, a unit converted)."""


__all__ = [
    "BellowsError",
    "SignalNotFoundError",
    "RecordingError",
    "DataError",
    "UsageError",
    "FileError",
    "BellowsWarning",
]
