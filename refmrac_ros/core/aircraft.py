"""The paper's aircraft example (Section 6).

Linearised longitudinal dynamics ``x_a = [U_b, W_b, Q_b, theta_b]`` with the
elevator angle as input and the pitch angle as output (eq. (6.2)); the
leader's LQR gain ``k_1m`` as printed.
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.core.lti import StateSpace

#: ``A_a`` of eq. (6.2).
A_a = np.array([
    [-0.026373, 0.12687, -12.926, -32.169],
    [-0.25009, -0.80174, 220.55, -0.16307],
    [0.000171, -0.00754, -0.5510, -0.000334],
    [0.0, 0.0, 1.0, 0.0],
])
#: ``b_a`` of eq. (6.2).
b_a = np.array([0.010887, -0.18577, -0.022966, 0.0])
#: Output: the Euler pitch angle (rad).
c_a = np.array([0.0, 0.0, 0.0, 1.0])
#: Printed LQR gain of the leader, ``u_m = k_1m^T x_m + v_m`` (eq. (6.5)).
k_1m = np.array([0.003614, -0.306976, 262.056954, 999.941914])


def aircraft() -> StateSpace:
    """The aircraft model ``(A_a, b_a, c_a)``, used for both leader and follower."""
    return StateSpace.from_arrays(A_a, b_a, c_a, "aircraft")
