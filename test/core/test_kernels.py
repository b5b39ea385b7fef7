"""The kernel's products (``kernels._sliced``) against row-by-row scalar sums in plain Python floats."""

import numba
import numpy as np
import pytest

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core import kernels


def dense(M, x, B=(), s=()):
    """``M x + sum B_i s_i`` row by row as the dense step adds it: ``M``'s terms in ascending columns, then per
    signal column the signals' terms (two of them added together first), in Python floats (one rounding per
    product and per sum, nothing fused).
    """
    out = []
    for r in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += float(M[r, j]) * float(x[j])
        for j in range(B[0].shape[1] if B else 0):
            terms = [float(Bi[r, j]) * float(si[j]) for Bi, si in zip(B, s, strict=True)]
            acc += terms[0] if len(terms) == 1 else terms[0] + terms[1]
        out.append(acc)
    return np.array(out)


@pytest.mark.parametrize("design,u_hold", [("continuous", "zoh"), ("sampled", "zoh"), ("sampled", "ramp")])
def test_the_vector_products_round_as_scalar_sums(design, u_hold):
    # The products keep a slice's four rows in one vector register (kernels._madd4): each lane must round exactly as
    # the scalar sum does, or Figures 1-4 would change in the last bits.  Inputs of every magnitude from 1e-300 to
    # 1e30, of both signs, so that a fused multiply-add or a reordered sum would show.
    raw = load_scenario("config/fig1.yaml").raw
    sc = scenario_from_dict(dict(raw, controller=dict(raw["controller"], design=design, u_hold=u_hold)))
    c = sc.make_controller()
    b = c.bank
    rng = np.random.default_rng(7)

    def signal(n):
        return rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-300, 30, n) * rng.uniform(1, 2, n)

    z, s1, s2 = signal(b.Phi.shape[0]), signal(c.s_now.size), signal(c.s_now.size)
    G1, Dw = b.G1.copy(), b.Dw.copy()
    G1[:, :2] = Dw[:, :2] = 0.0          # the step's own terms of u and v (kernels.controller_step), not the tables'
    late = bool(b.late)
    cases = [
        (kernels.P_Z, z, s1, s2, True, dense(b.Phi, z, (b.G0, G1), (s1, s2))),
        (kernels.P_W, z, s2, s1, late, dense(b.Cw, z, (Dw, b.Dp) if late else (Dw,), (s2, s1) if late else (s2,))),
        (kernels.P_CZ, z, z, z, False, dense(b.Cz, z)),
        (kernels.P_CV, z, z, z, False, dense(b.cv[None, :], z)),
    ]
    for p, x, a, bb, pair, want in cases:
        out = np.full(64, np.nan)
        kernels._sliced(b.nz, b.nzv, p, x, a, bb, out, pair)
        rows = np.arange(want.size)
        if p == kernels.P_Z:              # the copy rows are the step's, outside the products
            cp = int(b.nz[kernels.N_COPY])
            rows = np.setdiff1d(rows, b.nz[cp + 3:cp + 3 + 2 * int(b.nz[cp:cp + 3].sum()):2])
        assert np.isfinite(want[rows]).all()
        assert np.array_equal(out[rows], want[rows]), (p, np.max(np.abs(out[rows] - want[rows])))


def test_the_vector_multiply_add_refuses_a_strided_array():
    # _madd4 loads four doubles at once: a strided view would read the wrong entries, so typing refuses it.
    @numba.njit
    def first_lanes(vals):
        return kernels._madd4(0.0, 0.0, 0.0, 0.0, vals, np.uint64(0), 2.0)

    vals = np.arange(8.0)
    assert first_lanes(vals) == (0.0, 2.0, 4.0, 6.0)
    with pytest.raises(numba.core.errors.TypingError):
        first_lanes(vals[::2])
