"""The scheme vocabulary: which controllers exist and which signals each uses.

A leaf module (numpy-free, imports nothing above :mod:`refmrac_ros.errors`),
so the design, the assumption checks, the controller and the config can all
use it without importing each other.
"""

from __future__ import annotations

from refmrac_ros.validators import choice

#: The four schemes of Sections 3 and 4: (feedback, leader signal).
SCHEMES = ("sf_xm", "sf_ym", "of_xm", "of_ym")
#: The partial-state schemes of Section 5 ("Partial-State Feedback Control Designs"): the follower's
#: partial state ``y_0 = C_0 x`` in place of ``x`` or ``y``, with the three expansions of ``theta_3* r_m``:
#: from ``x_m``, from ``y_m`` (the ``beta`` form) and from ``y_m0 = C_m0 x_m`` (the ``gamma`` form).
PARTIAL_SCHEMES = ("ps_xm", "ps_ym", "ps_ym0")
#: Baselines for comparison: the traditional output-feedback MRAC of
#: Section 2 (eq. (2.1)) with ``r_m = P_m(s)[y_m]`` from filtered derivatives.
BASELINES = ("of_mrac",)
#: Every controller a scenario or node can choose.
CONTROLLERS = SCHEMES + PARTIAL_SCHEMES + BASELINES
SCHEME_TITLES = {
    "sf_xm": "state feedback using x_m (Section 3.1)",
    "sf_ym": "state feedback using y_m (Section 3.2)",
    "of_xm": "output feedback using x_m (Section 4.1)",
    "of_ym": "output feedback using y_m (Section 4.2)",
    "ps_xm": "partial-state feedback using x_m (Section 5)",
    "ps_ym": "partial-state feedback using y_m (Section 5, the beta form)",
    "ps_ym0": "partial-state feedback using y_m0 = C_m0 x_m (Section 5, the gamma form)",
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


def uses_partial_state(scheme: str) -> bool:
    """True for the partial-state schemes (the controller measures ``y_0 = C_0 x``, Section 5)."""
    return check_scheme(scheme).startswith("ps")


def uses_output_feedback_filters(scheme: str) -> bool:
    """True when the follower's side has the filters ``a(s)/Lambda(s)`` (output and partial-state feedback)."""
    return not uses_state_feedback(scheme)


def uses_leader_partial_state(scheme: str) -> bool:
    """True for the ``y_m0`` scheme: filters ``a(s)/Lambda_e(s)`` of ``u_m`` and ``y_m0 = C_m0 x_m``."""
    return check_scheme(scheme).endswith("ym0")


def is_baseline(scheme: str) -> bool:
    """True for the traditional MRAC baseline (needs the differentiator's time constant)."""
    return check_scheme(scheme) in BASELINES
