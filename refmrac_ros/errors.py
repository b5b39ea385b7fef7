"""Exceptions raised by refmrac_ros.

Every error a user can cause derives from :class:`RefmracError`; the
command-line tools print its message on one line and exit with status 2,
without a traceback.
"""

from __future__ import annotations


class RefmracError(Exception):
    """Base class of every error the package raises on purpose."""


class ConfigError(RefmracError, ValueError):
    """A scenario config or parameter is malformed.

    The message names the field (dotted path) and the reason.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)


class AssumptionError(RefmracError, ValueError):
    """A model violates one of the paper's assumptions (A1), (A2).

    Raised by the design checks before any controller is built.
    """

    def __init__(self, what: str, reason: str) -> None:
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


class DimensionError(AssumptionError):
    """Matrices, vectors or polynomials of inconsistent sizes."""
