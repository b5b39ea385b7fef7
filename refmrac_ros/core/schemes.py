"""The scheme vocabulary: which controllers exist and which signals each uses.

A leaf module (numpy-free, imports nothing above :mod:`refmrac_ros.errors`),
so the design, the assumption checks, the controller and the config can all
use it without importing each other.
"""

from __future__ import annotations

from refmrac_ros.validators import choice

#: The four schemes of Sections 3 and 4: (feedback, leader signal).
SCHEMES = ("sf_xm", "sf_ym", "of_xm", "of_ym")
#: Baselines for comparison: the traditional output-feedback MRAC of
#: Section 2 (eq. (2.1)) with ``r_m = P_m(s)[y_m]`` from filtered derivatives.
BASELINES = ("of_mrac",)
#: Every controller a scenario or node can choose.
CONTROLLERS = SCHEMES + BASELINES
SCHEME_TITLES = {
    "sf_xm": "state feedback using x_m (Section 3.1)",
    "sf_ym": "state feedback using y_m (Section 3.2)",
    "of_xm": "output feedback using x_m (Section 4.1)",
    "of_ym": "output feedback using y_m (Section 4.2)",
    "of_mrac": "traditional output-feedback MRAC with differentiated y_m (Section 2, baseline)",
}


def check_scheme(scheme: str) -> str:
    """``scheme`` if it names a controller, else :class:`~refmrac_ros.errors.ConfigError`."""
    return choice(scheme, "scheme", CONTROLLERS)


def uses_state_feedback(scheme: str) -> bool:
    """True for the state-feedback schemes of Section 3 (the controller needs the plant's state)."""
    return check_scheme(scheme).startswith("sf")


def uses_leader_state(scheme: str) -> bool:
    """True for the ``x_m`` schemes (the controller needs the leader's state)."""
    return check_scheme(scheme).endswith("xm")


def uses_leader_observer(scheme: str) -> bool:
    """True for the ``y_m`` schemes, whose filters ``a(s)/Lambda_e(s)`` estimate ``x_m`` (eq. (3.26))."""
    return check_scheme(scheme).endswith("ym")


def is_baseline(scheme: str) -> bool:
    """True for the traditional MRAC baseline (needs the differentiator's time constant)."""
    return check_scheme(scheme) in BASELINES
