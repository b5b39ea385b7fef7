"""Exceptions raised by refmrac_ros.

Every error a user can cause derives from :class:`RefmracError`; the
command-line tools print its message on one line and exit with status 2,
without a traceback. Every error has a ``.field`` (the dotted path of the
value at fault, ``""`` when no single value is) and a ``.reason``.

The taxonomy:

- :class:`ConfigError`: an argument, config entry or node parameter that is
  malformed or out of range;
- :class:`DimensionError`: sizes that do not fit together (matrix shapes,
  polynomial degrees, vector lengths);
- :class:`AssumptionError`: a model that violates the paper's assumptions
  (A1) or (A2), or their counterparts for the sampled design;
- :class:`OutputError`: an output path that cannot be written as asked (a
  symlink, an existing file, a full disk);
- run, log, message and CDR errors of the tools above the core, defined next
  to the code that raises them and derived from :class:`RefmracError`.
"""

from __future__ import annotations

from typing import TypeVar

_E = TypeVar("_E", bound="RefmracError")


def _rebuild(cls: type[RefmracError], field: str, reason: str) -> RefmracError:
    """Unpickle an error whatever its constructor's signature (for process pools)."""
    exc = cls.__new__(cls)
    RefmracError.__init__(exc, reason, field=field)
    return exc


class RefmracError(Exception):
    """Base class of every error the package raises on purpose.

    Parameters
    ----------
    reason : str
        What is wrong, as a sentence fragment.
    field : str, optional
        The dotted path of the value at fault; the message is ``field: reason``.
    """

    def __init__(self, reason: str, *, field: str = "") -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)

    def at(self: _E, field: str) -> _E:
        """The same error (same class and reason) naming another field.

        Callers that know where a core value came from (a config path, a node
        parameter) re-label the core's field name with it.
        """
        exc = _rebuild(type(self), field, self.reason)
        return exc  # type: ignore[return-value]

    def __reduce__(self):
        return _rebuild, (type(self), self.field, self.reason)


class ConfigError(RefmracError, ValueError):
    """A scenario config entry, argument or parameter is malformed.

    The message names the field (dotted path) and the reason.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason, field=field)


class DimensionError(RefmracError, ValueError):
    """Matrices, vectors or polynomials of inconsistent sizes."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason, field=field)


class AssumptionError(RefmracError, ValueError):
    """A model violates one of the paper's assumptions (A1), (A2), or a sampled-design counterpart.

    Raised by the design checks before any controller is built.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason, field=field)


class OutputError(RefmracError, OSError):
    """An output file or folder that cannot be written as asked; ``field`` is its path, or the option naming it."""


class SweepError(RefmracError, RuntimeError):
    """A sweep cannot go on (its workers keep dying, its Dask scheduler is lost); the finished rows are kept."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
