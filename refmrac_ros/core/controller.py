"""Adaptive controllers in the unified form ``u = theta^T omega`` (Section 5).

The controller knows only what the paper allows: the plant's order ``n``,
relative degree ``n*`` (through ``P_m``) and ``sign[k_p]``, the leader's
order ``n_m`` (for the size of ``x_m`` or of the observer filters), and
the design choices ``P_m``, ``Lambda``, ``Lambda_e``, ``Gamma``,
``gamma``.  It never needs the leader's model ``(A_m, b_m, c_m)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.assumptions import check_stable_poly, sign_of_kp
from refmrac_ros.core.laws import DEFAULT_LAW, AdaptiveLaw, covariance_of, default_law
from refmrac_ros.core.lti import (
    U_HOLDS,
    StateSpace,
    a_vector_poly,
    companion,
    foh,
    memo_by_value,
    output_row,
    poly_from_roots,
    ramp,
    zoh,
)
from refmrac_ros.core.robust import PAPER, RobustLaw
from refmrac_ros.core.sampled import MEASURED_DEGREE, in_basis, regressor_basis, sampled_matrices, similar
from refmrac_ros.core.schemes import (
    check_scheme,
    is_baseline,
    uses_leader_observer,
    uses_leader_partial_state,
    uses_leader_state,
    uses_partial_state,
    uses_state_feedback,
)
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError
from refmrac_ros.validators import MAX_RATE, choice, number

#: Channel indices in the controller's signal vector (see :mod:`kernels`).
CH_U, CH_V, CH_UM, CH_Y, CH_YM = range(5)
HOLDS = ("zoh", "foh")
#: Where a slope jump's coefficient ``kappa`` comes from at run time (:attr:`FilterBank.kinks`).
KAPPA_RHO, KAPPA_LEADER_FIT, KAPPA_RHO_THETA_UM = 0, 1, 2
#: ``continuous``: the paper's continuous-time design with exactly discretised
#: filters (Figures 1-4); ``sampled``: the hold-compensated sampled-data design
#: of :mod:`refmrac_ros.core.sampled` (``docs/sampled_design.md``).
DESIGNS = ("continuous", "sampled")
#: The design of a scenario or controller that names none: the sampled design, whose error floor falls as ``h^3``
#: behind leaders unlike the follower (docs/adaptive_laws.md, "Defaults"); the paper's figures name ``continuous``.
DEFAULT_DESIGN = "sampled"
#: Coordinates of the sampled design's filter blocks (:func:`build_filter_bank`).
BASES = ("regressor", "companion")


@dataclass(frozen=True)
class FilterBank:
    """Exactly discretised filters generating ``omega``, ``zeta`` and ``W_m[theta^T omega]``.

    Continuous filters ``a(s)/Lambda(s)`` (eq. (2.2)), ``a(s)/Lambda_e(s)``
    (eq. (3.26)) and ``W_m(s) = 1/P_m(s)`` are realised per input channel
    in controllable canonical form with the common denominator
    (``Lambda P_m`` or ``P_m``), so that ``zeta = W_m[omega]`` comes from the
    same state as ``omega``.  Channels ``u``, ``u_m`` and ``v`` are piecewise
    constant (exact ZOH); measured channels use ``hold``.

    Attributes
    ----------
    Phi : ndarray, shape (N, N)
    G0, G1 : ndarray, shape (N, n_s)
        ``z_k = Phi z_{k-1} + G0 s_{k-1} + G1 s_k``.
    Cw, Dw : ndarray, shape (n_theta, N), (n_theta, n_s)
        ``omega_k = Cw z_k + Dw s_k`` (``+ Dp s_{k-1}``).
    Cz : ndarray, shape (n_theta, N)
        ``zeta_k = Cz z_k``.
    cv : ndarray, shape (N,)
        ``W_m[theta^T omega]_k = cv z_k``.
    A, B : ndarray, shapes (N, N), (N, n_s)
        The continuous-time filters ``dz/dt = A z + B s`` before discretisation.
    names : list of str
        Paper names of the entries of ``theta`` (``theta_1.0``, ``k_22`` ...).
    nz : ndarray of int64
        Where the matrices above are nonzero (:func:`sparsity`), so that the
        kernel skips the zeros; computed on construction.
    nzv : ndarray, shape (8 nz.size,)
        Their values, aligned with ``nz`` (:func:`sparse_values`); computed on construction.
    kinks : ndarray of int64, shape (n_k, 2)
        Ramp hold only: the measured signals whose slope jumps are removed at run time, as
        ``[source of kappa, channel]`` (:func:`slope_jumps`): :data:`KAPPA_RHO` (``kappa = rho``: ``y``
        of an ``n* = 1`` follower), :data:`KAPPA_LEADER_FIT` (``kappa = b_m`` of the kernel's fit of a
        first-order leader: ``x_m``) or :data:`KAPPA_RHO_THETA_UM` (``rho`` times ``theta``'s direct
        term in ``u_m``: ``y_m`` in ``of_ym``).  No rows otherwise.
    Ku, Kp : ndarray, shapes (n_k, N, N + n_s), (n_k, 2 n_theta, N + n_s)
        Their corrections per unit ``kappa`` (:func:`refmrac_ros.core.sampled.kink_maps`).
    Dp : ndarray, shape (n_theta, n_s), or None
        The sampled design's regressor terms of the previous sample ``s_{k-1}`` (None: zero).
    late : bool
        The sampled (held) design: the rows of the update that copy one entry (its history of samples) are
        applied after the regressor is computed, in place; the regressor reads the history before the shift
        (:func:`refmrac_ros.core.sampled.sampled_matrices`).
    ki, kv : ndarray
        For the kernel, computed on construction: first a row ``[KAPPA_LEADER_FIT, 2, channel, 0]`` (value 0)
        naming the channel the kernel fits the leader on, if any; then the nonzeros of ``Ku`` and ``Kp`` as
        ``[source of kappa, 0 (update) or 1 (prediction), row, column]`` with their values.
    """

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Cw: np.ndarray
    Dw: np.ndarray
    Cz: np.ndarray
    cv: np.ndarray
    names: list[str] = field(default_factory=list)
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    kinks: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    Ku: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    Kp: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    Dp: np.ndarray | None = None
    late: bool = False
    nz: np.ndarray = field(init=False, repr=False, compare=False)
    nzv: np.ndarray = field(init=False, repr=False, compare=False)
    ki: np.ndarray = field(init=False, repr=False, compare=False)
    kv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.Dp is None:
            object.__setattr__(self, "Dp", np.zeros_like(self.Dw))
        object.__setattr__(self, "nz", sparsity(self.Phi, self.G0, self.G1, self.Cw, self.Dw, self.Cz, self.cv,
                                                self.Dp, self.late))
        object.__setattr__(self, "nzv", sparse_values(self.nz, self.Phi, self.G0, self.G1, self.Cw, self.Dw, self.Cz,
                                                      self.cv, self.Dp))
        parts = [(KAPPA_LEADER_FIT, 2, c, 0, 0.0) for kind, c in self.kinks if kind == KAPPA_LEADER_FIT]
        parts += [(self.kinks[k, 0], phase, r, c, M[k, r, c]) for phase, M in enumerate((self.Ku, self.Kp))
                  for k, r, c in zip(*np.nonzero(M), strict=True)]
        object.__setattr__(self, "ki", np.array([q[:4] for q in parts], dtype=np.int64).reshape(-1, 4))
        object.__setattr__(self, "kv", np.array([q[4] for q in parts], dtype=float))

    @property
    def n_theta(self) -> int:
        """Number of parameters ``n_theta`` (rows of ``Cz``)."""
        return self.Cz.shape[0]

    @property
    def ramp(self) -> bool:
        """True for the ramp hold on ``u``: ``Cw``, ``Dw`` then have the moment rows too, and ``delta_k``
        is the last filter state (:func:`refmrac_ros.core.sampled.ramp_maps`).
        """
        return self.Cw.shape[0] > self.Cz.shape[0]


#: Rows per slice of :func:`sparsity`: the kernel keeps one slice's rows in four accumulators, one vector register
#: (four doubles; :func:`refmrac_ros.core.kernels._madd4`).
SLICE = 4
#: The cost model the slicing minimises (per slice, and per column, of a one-row and of a wider slice, in units of a
#: column): a column costs one multiply-add either way, a wider slice more to set up and write, but it does up to four
#: rows at once.  Chosen by the products' time (the kernel's four products as the step calls them, 1,000,000 calls,
#: median of 5) on Figures 1 and 3, the unlike leader and partial Figure 1, both designs, among five models: 621.8 ns
#: summed against 627.2 to 639.4 (639.4: the model of the scalar accumulators before them).  The slicing changes no
#: result: a zero in a slice adds an exact zero.
SLICE_COST = ((4.0, 1.0), (10.0, 1.0))


def _slices(first: np.ndarray, second: np.ndarray) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """Consecutive rows of two boolean patterns with the same rows in slices ``(r0, r1, columns of the first,
    columns of the second)``, every row in exactly one, of least total :data:`SLICE_COST` (a dynamic programme).
    """
    n = first.shape[0]
    best = [0.0] + [np.inf] * n
    back = [0] * (n + 1)
    for i in range(1, n + 1):
        for j in range(max(0, i - SLICE), i):
            fixed, per_col = SLICE_COST[i - j > 1]
            c = best[j] + fixed + per_col * int(first[j:i].any(axis=0).sum() + second[j:i].any(axis=0).sum())
            if c < best[i]:
                best[i], back[i] = c, j
    out = []
    i = n
    while i > 0:
        j = back[i]
        out.append((j, i, np.flatnonzero(first[j:i].any(axis=0)), np.flatnonzero(second[j:i].any(axis=0))))
        i = j
    return out[::-1]


def _products(Phi, G0, G1, Cw, Dw, Cz, cv, Dp=None) -> tuple[tuple[np.ndarray, ...], ...]:
    """The kernel's four products, each as its matrices: the first is applied to the filter state ``z``, the others
    (if any) to the signals: ``Phi`` with ``(G0, G1)`` (of ``s_{k-1}``, ``s_k``), ``Cw`` with ``Dw`` (of ``s_k``)
    and ``Dp`` (of ``s_{k-1}``; zero but in the sampled held design), ``Cz``, ``cv`` as one row.
    """
    row = np.atleast_2d(cv)
    # The step sets s_now's u and v to 0 until it has solved for them and reads Dw's columns of them itself (the
    # sampled design's coefficients of the u it sets): their terms in the tables would add exact zeros.
    G1, Dw = G1.copy(), Dw.copy()
    G1[:, [CH_U, CH_V]] = 0.0
    Dw[:, [CH_U, CH_V]] = 0.0
    return ((Phi, G0, G1), (Cw, Dw) if Dp is None else (Cw, Dw, Dp), (Cz,), (row,))


def copy_rows(Phi, G0, G1) -> list[tuple[int, int, int]]:
    """The rows of the update ``Phi z + G0 s_prev + G1 s_now`` that copy one entry: ``(row, source, index)`` with
    ``source`` 0 for ``z``, 1 for ``s_prev``, 2 for ``s_now``.

    Such a row has a single coefficient, 1: the sampled design's history of the measured signals and of the held
    inputs (a shift register), which the kernel copies instead of multiplying out (the same value).
    """
    out = []
    for r in range(Phi.shape[0]):
        terms = [(src, j) for src, M in enumerate((Phi, G0, G1)) for j in np.flatnonzero(M[r])]
        if len(terms) == 1 and (Phi, G0, G1)[terms[0][0]][r, terms[0][1]] == 1.0:
            out.append((r, terms[0][0], int(terms[0][1])))
    return out


def sparsity(Phi, G0, G1, Cw, Dw, Cz, cv, Dp=None, late: bool = False) -> np.ndarray:
    """Where a filter bank's products have terms, in slices of rows, for :func:`kernels.controller_step`.

    Four products, ``Phi z + G0 s_prev + G1 s_now``, ``Cw z + Dw s``, ``Cz z`` and ``cv z``, packed into one int64
    array: entry ``k`` (``k < 4``, :data:`kernels.P_Z` ...) is where product ``k``'s table starts; a table is the number of
    slices, then per slice ``[r0, rows, q0, q1, q2, q3]``: the slice covers rows ``r0 .. r0 + rows - 1`` (at most
    :data:`SLICE`, every row in one slice), the columns ``nz[q0:q1]`` of ``z`` and ``nz[q2:q3]`` of the signals,
    ascending, where any of its rows has a nonzero.  The kernel adds each row's terms of ``z``, then those of the
    signals, in ascending column order, as the dense products do; a zero inside a slice adds an exact zero, so the
    results are bit for bit those of the dense step.  Entry :data:`kernels.N_DUV` points to the rows of ``Dw`` with
    a coefficient of ``u`` or of ``v`` (the sampled design's; none in the continuous design), as
    ``[count, rows...]``, ascending; the kernel reads those two columns of ``Dw`` itself, the held design over the
    rows from the first listed to the last.  The rows of the first product that copy one entry
    (:func:`copy_rows`) are in no slice: entry :data:`kernels.N_COPY` points to their counts by source (``z``,
    ``s_prev``, ``s_now``), then to ``(row, index)`` of each, by source; those from ``z`` by descending row, so
    that a shift register can be copied in place.  Entry :data:`kernels.N_ROWS` is the number of leading rows the
    kernel moves from the update to ``z``: all of them, or (``late``: the sampled held design, whose regressor has
    the terms ``Dp`` of ``s_prev``) those before its copy rows, which it then applies in place after the
    regressor.
    """
    tables, cols = [], []
    head = 7
    products = _products(Phi, G0, G1, Cw, Dw, Cz, cv, Dp)
    copies = copy_rows(*products[kernels.P_Z])
    copies = sorted(copies, key=lambda c: (c[1], -c[0]))   # by source, z's by descending row
    n_rows = Phi.shape[0] - len(copies) if late else Phi.shape[0]
    if late and sorted(r for r, _, _ in copies) != list(range(n_rows, Phi.shape[0])):
        raise ValueError("a late shift needs the copy rows last")
    for k, mats in enumerate(products):
        first = mats[0] != 0
        second = np.zeros((first.shape[0], 0), dtype=bool)
        for M in mats[1:]:
            second = (M != 0) if second.shape[1] == 0 else second | (M != 0)
        sliced = np.ones(first.shape[0], dtype=bool)
        if k == 0:
            sliced[[r for r, _, _ in copies]] = False
        table = []
        rows = np.flatnonzero(sliced)
        for run in np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1):
            if run.size:       # a run of consecutive rows, sliced on its own
                a, b = int(run[0]), int(run[-1]) + 1
                table += [(a + r0, a + r1, ca, cb) for r0, r1, ca, cb in _slices(first[a:b], second[a:b])]
        tables.append(table)
    coupled = np.flatnonzero((Dw[:, 0] != 0) | (Dw[:, 1] != 0))
    size = head + sum(1 + 6 * len(t) for t in tables) + 1 + coupled.size + 3 + 2 * len(copies)
    out = [0] * head
    at = size
    for k, t in enumerate(tables):
        out[k] = len(out)
        out.append(len(t))
        for r0, r1, ca, cb in t:
            out += [r0, r1 - r0, at, at + ca.size, at + ca.size, at + ca.size + cb.size]
            cols += [ca, cb]
            at += ca.size + cb.size
    out[kernels.N_DUV] = len(out)
    out += [coupled.size, *coupled.tolist()]
    out[kernels.N_ROWS] = n_rows
    out[kernels.N_COPY] = len(out)
    out += [sum(1 for c in copies if c[1] == src) for src in range(3)]
    out += [v for src in range(3) for row, s, j in copies if s == src for v in (row, j)]
    return np.concatenate([np.array(out, dtype=np.int64)] + [c.astype(np.int64) for c in cols])


def sparse_values(nz, Phi, G0, G1, Cw, Dw, Cz, cv, Dp=None) -> np.ndarray:
    """The values of :func:`sparsity`'s slices: ``v[4 q + l]`` is row ``r0 + l``'s coefficient of column ``nz[q]``
    (of ``Phi``, ``Cw``, ``Cz``, ``cv`` for the columns of ``z``; of ``G0`` or ``Dw`` for those of the signals; 0
    where the row has none, and past the slice's rows), ``v[4 nz.size + 4 q + l]`` the same for ``G1``.

    The kernel reads one array in order instead of indexing each matrix by row and column.
    """
    L = nz.size
    v = np.zeros(2 * SLICE * L)
    for k, mats in enumerate(_products(Phi, G0, G1, Cw, Dw, Cz, cv, Dp)):
        o = int(nz[k])
        for g in range(int(nz[o])):
            r0, nr, q0, q1, q2, q3 = (int(x) for x in nz[o + 1 + 6 * g:o + 7 + 6 * g])
            for m, (M, lo, hi) in enumerate([(mats[0], q0, q1)] + [(M, q2, q3) for M in mats[1:]]):
                at = SLICE * L if m == 2 else 0      # G1's values after everything else
                for q in range(lo, hi):
                    v[at + SLICE * q:at + SLICE * q + nr] = M[r0:r0 + nr, nz[q]]
    return v


def check_partial_sizes(scheme: str, n: int, n_m: int, n_0: int, n_m0: int) -> tuple[int, int]:
    """``(n_0, n_m0)`` when they fit ``scheme`` (sizes of ``y_0`` and ``y_m0``), else a one-line error."""
    for name, v in (("n_0", n_0), ("n_m0", n_m0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ConfigError(name, f"must be a non-negative integer, got {v!r:.40}")
    n_0, n_m0 = int(n_0), int(n_m0)
    for name, k, order, used, what, full in (
            ("n_0", n_0, n, uses_partial_state(scheme), "measured signals y_0 = C_0 x", "state feedback: sf_*"),
            ("n_m0", n_m0, n_m, uses_leader_partial_state(scheme), "leader signals y_m0 = C_m0 x_m", "use ps_xm")):
        if used and not 1 <= k < order:
            raise DimensionError(name, f"{scheme} needs 1 <= {name} < {order} {what}, got {name} = {k}"
                                       + (f" ({name} = {order}: {full})" if k >= order else ""))
        if k and not used:
            raise ConfigError(name, f"{scheme} has no {what}")
    return n_0, n_m0


def signal_size(n: int, n_m: int, n_0: int = 0, n_m0: int = 0) -> int:
    """Length of the controller's signal vector ``[u, v, u_m, y, y_m, x, x_m, y_0, y_m0]``."""
    return 5 + n + n_m + n_0 + n_m0


def regressor_layout(scheme: str, n: int, n_m: int, n_0: int = 0, n_m0: int = 0) -> list[tuple[str, str, int, int, int]]:
    """Blocks of ``omega`` for a scheme: ``(name, kind, channel, size, width)``.

    ``kind`` is ``"filt"`` (``a(s)/Lambda[q]`` or ``a(s)/Lambda_e[q]`` of the
    ``width`` signals from ``channel`` on: ``size = width deg Lambda``
    entries, power-major as the paper's ``A_2(s) = [I, s I, ...]^T``),
    ``"direct"`` (the ``size`` signals from ``channel`` on) or ``"diff"``
    (the baseline's ``r = P_m(s)/(tau s + 1)^{n*} [y_m]``).  Orders follow
    eqs. (2.1), (3.12), (3.31), (4.5), (4.17) and, for the partial-state
    schemes (``n_0`` entries of ``y_0``, ``n_m0`` of ``y_m0``), Section 5's
    ``u = theta_1^T omega_1 + theta_2^T omega_2 + theta_20^T y_0 + theta_3 r_m``.
    """
    check_scheme(scheme)
    x_ch, xm_ch = 5, 5 + n
    y0_ch, ym0_ch = 5 + n + n_m, 5 + n + n_m + n_0
    if is_baseline(scheme):
        return [("theta_1", "filt", CH_U, n - 1, 1), ("theta_2", "filt", CH_Y, n - 1, 1),
                ("theta_20", "direct", CH_Y, 1, 1), ("theta_3", "diff", CH_YM, 1, 1)]
    sf = uses_state_feedback(scheme)
    if sf:
        plant = [("k_1", "direct", x_ch, n, n)]
        p = "k"
    elif uses_partial_state(scheme):
        d = n - n_0
        plant = [("theta_1", "filt", CH_U, d, 1), ("theta_2", "filt", y0_ch, n_0 * d, n_0),
                 ("theta_20", "direct", y0_ch, n_0, n_0)]
        p = "theta"
    else:
        plant = [("theta_1", "filt", CH_U, n - 1, 1), ("theta_2", "filt", CH_Y, n - 1, 1),
                 ("theta_20", "direct", CH_Y, 1, 1)]
        p = "theta"
    if uses_leader_state(scheme):
        lead = [(f"{p}_21" if sf else "theta_31", "direct", xm_ch, n_m, n_m),
                (f"{p}_22" if sf else "theta_32", "direct", CH_UM, 1, 1)]
    elif uses_leader_partial_state(scheme):
        d_e = n_m - n_m0
        lead = [("theta_31", "filt", CH_UM, d_e, 1), ("theta_32", "filt", ym0_ch, n_m0 * d_e, n_m0),
                ("theta_33", "direct", ym0_ch, n_m0, n_m0), ("theta_34", "direct", CH_UM, 1, 1)]
    else:
        names = ("k_21", "k_22", "k_20", "k_3") if sf else ("theta_31", "theta_32", "theta_33", "theta_34")
        lead = [(names[0], "filt", CH_UM, n_m - 1, 1), (names[1], "filt", CH_YM, n_m - 1, 1),
                (names[2], "direct", CH_YM, 1, 1), (names[3], "direct", CH_UM, 1, 1)]
    return plant + lead


def is_leader_block(scheme: str, name: str) -> bool:
    """True for a block of :func:`regressor_layout` on the leader's side (``theta_3*``, ``k_2*`` times the
    parametrisation of ``r_m``): its entries depend on the leader, the others on the follower alone.
    The baseline ``of_mrac`` has none (its ``theta_3 = 1/k_p`` multiplies a filtered ``y_m``).
    """
    return not is_baseline(scheme) and name.startswith(("theta_3", "k_2", "k_3"))


def plant_part_mask(scheme: str, n: int, n_m: int, n_0: int = 0, n_m0: int = 0) -> np.ndarray:
    """``True`` for the entries of ``theta`` on the follower's side (bool, shape (n_theta,); :func:`is_leader_block`)."""
    return np.array([not is_leader_block(scheme, name) for name, _k, _c, size, _w in
                     regressor_layout(scheme, n, n_m, n_0, n_m0) for _ in range(size)], dtype=bool)


@memo_by_value()
def build_filter_bank(scheme: str, n: int, n_m: int, P_m, h: float, Lambda=None, Lambda_e=None,
                      hold: str = "zoh", diff_tau: float | None = None, design: str = "continuous",
                      n_0: int = 0, n_m0: int = 0, u_hold: str = "zoh", basis: str = "regressor") -> FilterBank:
    """Filter bank of ``scheme`` for sample period ``h`` (s).

    Parameters
    ----------
    scheme : {"sf_xm", "sf_ym", "of_xm", "of_ym", "of_mrac"}
    n, n_m : int
        Orders of the plant and of the leader.
    P_m : array_like
        Stable polynomial of degree ``n*``.
    h : float
        Sample period in seconds.
    Lambda, Lambda_e : array_like
        Stable monic polynomials of degrees ``n - 1`` and ``n_m - 1``.
    hold : {"zoh", "foh"}
        Hold assumed between samples of the measured signals ``y, y_m, x, x_m``.
    diff_tau : float, optional
        ``of_mrac`` only: time constant (s) of the differentiator
        ``r = P_m(s)/(tau s + 1)^{n*} [y_m]``, i.e. ``r = sum_i p_i y_m^(i)``
        with each derivative filtered by ``1/(tau s + 1)^{n*}``.
    design : {"continuous", "sampled"}
        ``sampled`` replaces the hold of the measured signals and the
        regressor used for ``u`` by those of :mod:`refmrac_ros.core.sampled`
        (``hold`` is then not used).
    n_0, n_m0 : int
        Partial-state schemes: entries of ``y_0 = C_0 x`` (``1 <= n_0 < n``;
        ``Lambda`` then has degree ``n - n_0``) and, for ``ps_ym0``, of
        ``y_m0 = C_m0 x_m`` (``1 <= n_m0 < n_m``; ``Lambda_e`` of degree
        ``n_m - n_m0``).  0 for the other schemes.
    u_hold : {"zoh", "ramp"}
        The hold on ``u``; ``ramp`` (``design: sampled`` only) sets a slope with every ``u_k``.
    basis : {"regressor", "companion"}
        ``design: sampled`` only: the coordinates of its filter blocks
        (:func:`refmrac_ros.core.sampled.regressor_basis`); ``companion``, those of the continuous design,
        computes the same signals with more terms per step.
    """
    choice(design, "design", DESIGNS)
    choice(u_hold, "u_hold", U_HOLDS)
    choice(basis, "basis", BASES)
    if u_hold == "ramp" and design != "sampled":
        raise ConfigError("u_hold", "u_hold: ramp needs design: sampled (add it: the continuous design holds u)")
    choice(hold, "hold", HOLDS)
    if not (np.isfinite(h) and h > 0):
        raise ConfigError("rate", "sample period must be positive and finite")
    n_star = len(np.trim_zeros(np.asarray(P_m, dtype=float), "f")) - 1
    P_m = check_stable_poly(P_m, "P_m", max(n_star, 1))
    n_0, n_m0 = check_partial_sizes(scheme, n, n_m, n_0, n_m0)
    layout = regressor_layout(scheme, n, n_m, n_0, n_m0)
    ns = signal_size(n, n_m, n_0, n_m0)
    y0_ch, ym0_ch = 5 + n + n_m, 5 + n + n_m + n_0
    den_of = {}
    if uses_partial_state(scheme):
        Lam = check_stable_poly(Lambda, "Lambda", n - n_0)
        for c in [CH_U, *range(y0_ch, y0_ch + n_0)]:
            den_of[c] = Lam
    elif not uses_state_feedback(scheme):
        if n < 2:
            raise DimensionError("plant", "output feedback needs a plant of order n >= 2")
        Lam = check_stable_poly(Lambda, "Lambda", n - 1)
        den_of[CH_U] = den_of[CH_Y] = Lam
    if uses_leader_observer(scheme):
        if n_m < 2:
            raise DimensionError("leader", "the y_m schemes need a leader of order n_m >= 2")
        Lam_e = check_stable_poly(Lambda_e, "Lambda_e", n_m - 1)
        den_of[CH_UM] = den_of[CH_YM] = Lam_e
    elif uses_leader_partial_state(scheme):
        Lam_e = check_stable_poly(Lambda_e, "Lambda_e", n_m - n_m0)
        for c in [CH_UM, *range(ym0_ch, ym0_ch + n_m0)]:
            den_of[c] = Lam_e
    if is_baseline(scheme):
        if diff_tau is None:
            raise ConfigError("diff_tau", f"{scheme} needs the differentiator time constant (s)")
        diff_tau = number(diff_tau, "diff_tau", positive=True, hi=1e3)
        den_of[CH_YM] = poly_from_roots([-1.0 / diff_tau] * n_star)   # (s + 1/tau)^{n*}, monic

    # One block per channel: (channel, filter numerator list for omega rows,
    # zeta rows), all over the channel's common denominator.
    rows_w: list[tuple[int, np.ndarray | str, int]] = []   # (channel, filter numerator or "direct"/"diff", row)
    names: list[str] = []
    row = 0
    for name, kind, ch, size, width in layout:
        for i in range(size):
            if kind == "filt":          # power-major: s^k/Lambda of signal j, k = i // width, j = i % width
                k, j = divmod(i, width)
                rows_w.append((ch + j, a_vector_poly(size // width - 1)[k], row))
            else:
                rows_w.append((ch + i if size > 1 else ch, kind, row))
            names.append(f"{name}.{i}" if size > 1 else name)
            row += 1
    n_theta = row
    # W_m[theta^T omega] is a filter of v of its own, except in the sampled design where a filter of u exists: its
    # W_m sees the applied u (docs/sampled_design.md, step 5), which that block, 1/(D P_m) [u], gives as
    # D(d/dt) z_1; a filter of v would repeat the block's P_m part (two states more to update every step).
    wm_of_u = design == "sampled" and any(c == CH_U for c, _, _ in rows_w)
    channels = sorted({c for c, _, _ in rows_w} | (set() if wm_of_u else {CH_V}))
    blocks = []  # (channel, A, b, offset)
    offset = 0
    for c in channels:
        den = np.polymul(den_of[c], P_m) if c in den_of else P_m
        F, g = companion(den)
        blocks.append((c, F, g, offset, den))
        offset += F.shape[0]
    N = offset
    A = np.zeros((N, N))
    B = np.zeros((N, ns))
    Cw = np.zeros((n_theta, N))
    Dw = np.zeros((n_theta, ns))
    Cz = np.zeros((n_theta, N))
    cv = np.zeros(N)
    where = {}
    for c, F, g, off, _den in blocks:
        d = F.shape[0]
        A[off:off + d, off:off + d] = F
        B[off:off + d, c] = g
        where[c] = (off, d)
    for c, num, r in rows_w:
        off, d = where[c]
        filtered = c in den_of
        if isinstance(num, str) and num == "diff":
            # r = P_m/(tau s + 1)^{n*} [y_m] = tau^-n* P_m^2 / (D P_m) [y_m] with D = (s + 1/tau)^{n*}:
            # biproper, so split off the direct term q = tau^-n*; zeta = W_m[r] = tau^-n* P_m/(D P_m) [y_m].
            assert diff_tau is not None                      # checked for the baseline above
            gain = diff_tau ** (-n_star)
            den = np.polymul(den_of[c], P_m)
            num_full = gain * np.polymul(P_m, P_m)
            rem = (num_full - gain * den)[1:]
            Dw[r, c] = gain
            Cw[r, off:off + d] = output_row(rem, d)
            Cz[r, off:off + d] = output_row(gain * P_m, d)
        elif isinstance(num, str):  # "direct"
            Dw[r, c] = 1.0
            # zeta = W_m[q] = Lambda/(Lambda P_m) [q] or 1/P_m [q]
            Cz[r, off:off + d] = output_row(den_of[c] if filtered else np.ones(1), d)
        else:
            Cw[r, off:off + d] = output_row(np.polymul(num, P_m), d)
            Cz[r, off:off + d] = output_row(num, d)
    off, d = where[CH_U if wm_of_u else CH_V]
    cv[off:off + d] = output_row(den_of.get(CH_U, np.ones(1)) if wm_of_u else np.ones(1), d)

    if design == "sampled":
        measured = [c for c in range(ns) if c not in (CH_U, CH_V, CH_UM) and (B[:, c].any() or Dw[:, c].any())]
        # Every measured signal has a continuous slope: y, y_m behind n* >= 2 (x, x_m, y_0 jump in slope).
        smooth = n_star >= 2 and not (uses_state_feedback(scheme) or uses_partial_state(scheme)
                                      or uses_leader_state(scheme))
        ramp = u_hold == "ramp"
        # The ramp: the cubic for every measured signal (a held u_k gives y's slope jumps for n* = 1, the ramp
        # only O(h^3) ones; docs/sampled_design.md, "The ramp hold").
        degree = MEASURED_DEGREE["smooth" if smooth or ramp else "slope_jumps"]
        kinks = slope_jumps(scheme, n, n_m, n_star, measured) if ramp else []
        m = sampled_matrices(A, B, Cw, Dw, h, measured, [CH_U, CH_V, CH_UM], CH_U, CH_UM, degree,
                             ramp=ramp, ch_v=CH_V, kinks=tuple((c, w) for _, c, w in kinks))
        pad = m["Na"] - N
        Cz_a = np.hstack([Cz, np.zeros((n_theta, pad))])
        cv_a = np.r_[cv, np.zeros(pad)]
        if basis == "regressor":
            wm = None
            if wm_of_u:                 # W_m[u] as a coordinate of the filter of u
                u_off, u_d = where[CH_U]
                wm = (u_off, cv[u_off:u_off + u_d])
            T = regressor_basis(Cw, [(off, F.shape[0], [r for cc, num, r in rows_w if cc == c and not isinstance(num, str)])
                                     for c, F, _g, off, _den in blocks], n_star, m["Na"], wm)
            m, Cz_a, cv_a = in_basis(T, m, Cz_a, cv_a)
            A, B = similar(T[:N, :N], A, np.linalg.inv(T[:N, :N])), T[:N, :N] @ B
        return FilterBank(m["Phi"], m["G0"], m["G1"], m["Cw"], m["Dw"], Cz_a, cv_a, names, A, B,
                          np.array([[kind, c] for kind, c, _ in kinks], dtype=np.int64).reshape(-1, 2),
                          m.get("Ku", np.zeros((0, 0, 0))), m.get("Kp", np.zeros((0, 0, 0))), m["Dp"], m["late"])
    Phi, Gz = zoh(A, B, h)
    if hold == "foh":
        _, Fa, Fb = foh(A, B, h)
    G0 = Gz.copy()
    G1 = np.zeros_like(Gz)
    if hold == "foh":
        measured = [c for c in range(ns) if c not in (CH_U, CH_V, CH_UM)]
        G0[:, measured] = Fa[:, measured]
        G1[:, measured] = Fb[:, measured]
    return FilterBank(Phi, G0, G1, Cw, Dw, Cz, cv, names, A, B)


def slope_jumps(scheme: str, n: int, n_m: int, n_star: int, measured: list[int]) -> list[tuple[int, int, int]]:
    """The measured signals whose slope jumps the ramp hold removes: ``(source of kappa, channel, input)``.

    Only where the controller can know by how much they jump (docs/sampled_design.md, "Slope jumps"):

    - ``y`` of an ``n* = 1`` follower jumps in slope with ``u`` by ``k_p``, estimated by ``rho``;
    - behind a first-order leader (``n_m = 1``, measured ``x_m``), ``x_m`` jumps with ``u_m`` by ``b_m``,
      which the kernel's fit of the leader's sampled model gives;
    - in ``of_ym`` with ``n* = 1``, ``y_m`` jumps with ``u_m`` by ``c_m b_m = k_p theta*_34``: ``rho`` times
      the last entry of ``theta``, the direct term in ``u_m`` (0 behind a leader of higher relative degree,
      whose ``y_m`` does not jump in slope).

    Not the follower's state ``x`` (its ``b`` is unknown) nor ``x_m`` of a leader of higher order.
    """
    out = []
    if n_star == 1 and CH_Y in measured:
        out.append((KAPPA_RHO, CH_Y, CH_U))
    if n_m == 1 and uses_leader_state(scheme) and (5 + n) in measured:
        out.append((KAPPA_LEADER_FIT, 5 + n, CH_UM))
    if n_star == 1 and scheme == "of_ym" and CH_Y in measured and CH_YM in measured:
        name, kind, ch, size, _ = regressor_layout(scheme, n, n_m)[-1]
        assert kind == "direct" and ch == CH_UM and size == 1, name      # KAPPA_RHO_THETA_UM reads theta[-1]
        out.append((KAPPA_RHO_THETA_UM, CH_YM, CH_UM))
    return out


def valid_rate(rate) -> float:
    """The sample rate (Hz) as a float: positive, finite and at most :data:`~refmrac_ros.validators.MAX_RATE`."""
    return number(rate, "rate", positive=True, hi=MAX_RATE)


def gain_matrix(Gamma, n_theta: int, name: str = "Gamma") -> np.ndarray:
    """``Gamma`` from a scalar (``Gamma I``), a diagonal list or a full matrix."""
    G = np.asarray(Gamma, dtype=float)
    if G.ndim == 0:
        if not float(G) > 0:
            raise ConfigError(name, f"must be positive, got {float(G):g}")
        G = float(G) * np.eye(n_theta)
    elif G.ndim == 1:
        if G.size != n_theta:
            raise DimensionError(name, f"diagonal must have n_theta = {n_theta} entries, got {G.size}")
        G = np.diag(G)
    if G.shape != (n_theta, n_theta):
        raise DimensionError(name, f"must be {n_theta} x {n_theta}, got shape {G.shape}")
    if not np.all(np.isfinite(G)):
        raise ConfigError(name, "entries must be finite")
    if not np.allclose(G, G.T, rtol=1e-12, atol=0):
        raise ConfigError(name, "must be symmetric")
    if np.min(np.linalg.eigvalsh(G)) <= 0:
        raise ConfigError(name, "must be positive definite")
    return np.ascontiguousarray(G)


@dataclass(kw_only=True)
class AdaptiveController:
    """Unified adaptive controller of Section 5 for any of the four schemes.

    Use :meth:`step` once per sample.  State that can be inspected:
    ``theta``, ``rho``, ``omega``, ``zeta``, ``e``, ``epsilon``, ``xi``, ``m2``.

    Parameters
    ----------
    scheme : {"sf_xm", "sf_ym", "of_xm", "of_ym", "of_mrac"}
    n, n_m : int
        Plant and leader orders.
    P_m, Lambda, Lambda_e : polynomial coefficients (highest power first).
    rate : float
        Sample rate (Hz).
    Gamma : float, (n_theta,) or (n_theta, n_theta)
    gamma : float
    sign_kp : {-1, +1}
    theta0 : ndarray, shape (n_theta,)
    rho0 : float
    hold : {"zoh", "foh"}
    robust : RobustLaw
        Robust modifications of the adaptive law (default: none, the paper's laws).
    diff_tau : float, optional
        Differentiator time constant (s) of the ``of_mrac`` baseline.
    adaptive : bool
        False gives the fixed controller ``u = theta(0)^T omega`` (the laws never run).
    design : {"continuous", "sampled"}
        Sampled-data implementation (see :func:`build_filter_bank`); default :data:`DEFAULT_DESIGN`.
    u_hold : {"zoh", "ramp"}
        The hold on ``u`` (``ramp``: :attr:`slope` goes with each ``u``; ``design: sampled`` only).
    law : AdaptiveLaw, optional
        Gradient (the paper's) or least squares, and the step (:mod:`refmrac_ros.core.laws`); None: least
        squares with its default settings at this rate (:func:`~refmrac_ros.core.laws.default_law`).
    n_0, n_m0 : int
        Partial-state schemes: sizes of the measured ``y_0 = C_0 x`` and (``ps_ym0``) ``y_m0 = C_m0 x_m``;
        the controller needs only these sizes, never ``C_0`` or ``C_m0``.
    """

    scheme: str
    n: int
    n_m: int
    P_m: np.ndarray
    rate: float
    Gamma: object
    gamma: float
    sign_kp: int
    theta0: np.ndarray
    rho0: float
    Lambda: np.ndarray | None = None
    Lambda_e: np.ndarray | None = None
    hold: str = "zoh"
    robust: RobustLaw = PAPER
    diff_tau: float | None = None
    adaptive: bool = True
    design: str = DEFAULT_DESIGN
    law: AdaptiveLaw | None = None
    n_0: int = 0
    n_m0: int = 0
    u_hold: str = "zoh"

    def __post_init__(self) -> None:
        self.rate = valid_rate(self.rate)
        self.h = 1.0 / self.rate
        self.bank = build_filter_bank(self.scheme, self.n, self.n_m, self.P_m, self.h,
                                      self.Lambda, self.Lambda_e, self.hold, self.diff_tau, self.design,
                                      self.n_0, self.n_m0, self.u_hold)
        if self.diff_tau is not None and self.diff_tau < 0.5 * self.h:
            # the differentiator's pole must be resolved by the sampling
            raise ConfigError("diff_tau", f"must be at least half a sample period ({0.5 * self.h:g} s), "
                                          f"got {self.diff_tau:g}")
        nt = self.bank.n_theta
        self.Gam = gain_matrix(self.Gamma, nt)
        self.gamma = number(self.gamma, "gamma", positive=True)
        self.sign_kp = sign_of_kp(self.sign_kp)
        if not self.sign_kp * self.rho0 > 0:
            raise ConfigError("rho0", f"must have the sign of k_p ({self.sign_kp:+d}), got {self.rho0:g}")
        theta0 = np.asarray(self.theta0, dtype=float).reshape(-1)
        if theta0.size != nt:
            raise DimensionError("theta0", f"must have n_theta = {nt} entries for {self.scheme}, got {theta0.size}")
        if not np.all(np.isfinite(theta0)) or not np.isfinite(self.rho0):
            raise ConfigError("theta0", "initial estimates must be finite")
        if not isinstance(self.robust, RobustLaw):
            raise ConfigError("robust", "must be a RobustLaw")
        self.robust.check_initial(theta0, float(self.rho0), self.sign_kp)
        if self.law is None:
            self.law = default_law(DEFAULT_LAW, self.h)
        if not isinstance(self.law, AdaptiveLaw):
            raise ConfigError("law", "must be an AdaptiveLaw")
        self.P0 = self.law.prior_factors(theta0, float(self.rho0),
                                         plant_part_mask(self.scheme, self.n, self.n_m, self.n_0, self.n_m0)) \
            if self.law.kind == "least_squares" else np.zeros((0, 0))
        self.P = self.P0.copy()
        self.mods = self.robust.vector()
        self.law.fill(self.mods, self.h, self.Gam, float(self.gamma), float(self.rho0), self.P0)
        self.theta = theta0.copy()
        self.rho = np.array([float(self.rho0)])
        N = self.bank.Phi.shape[0]
        ns = signal_size(self.n, self.n_m, self.n_0, self.n_m0)
        self.z = np.zeros(N)
        self.s_prev = np.zeros(ns)
        self.s_now = np.zeros(ns)
        self.omega = np.zeros(nt)
        self.zeta = np.zeros(nt)
        self.diag = np.zeros(kernels.N_DIAG)
        self.meas = np.zeros(ns - 2)
        self.work = np.empty(kernels.work_size(N, nt))
        # the first-order leader's fit (ramp hold behind one; otherwise unused), then the corrections' values
        self.kf = np.concatenate([kernels.fit_state(), self.bank.kv])
        self.k = 0

    @property
    def n_theta(self) -> int:
        """Number of parameters ``n_theta`` of this scheme."""
        return self.bank.n_theta

    def warm_up(self) -> None:
        """Compile (or load from cache) the step kernel on scratch state.

        A node calls this before its first real sample, so the first sample
        is not delayed by compilation; the controller's state is untouched.
        """
        kernels.controller_step(self.meas.copy(), self.z.copy(), self.s_prev.copy(), self.s_now.copy(),
                                self.theta.copy(), self.rho.copy(),
                                self.bank.Dw, self.bank.cv, self.bank.nz, self.bank.nzv, self.Gam,
                                self.P.copy(), self.P0, float(self.gamma), float(self.sign_kp), self.h, 1, self.mods, self.omega.copy(),
                                self.zeta.copy(), self.diag.copy(), 0, 0.0, self.work, self.bank.ki, self.kf.copy())

    @property
    def covariance(self) -> np.ndarray:
        """Least squares: the covariance ``P`` of ``beta = [rho theta; rho]``, shape (n_theta + 1, n_theta + 1).

        The kernel holds ``P`` as its UD factors in :attr:`P` (:func:`~refmrac_ros.core.laws.covariance_of`).
        """
        return covariance_of(self.P)

    @property
    def slope(self) -> float:
        """The slope (units of ``u`` per s) to apply with the last ``u``: ``u(t) = u_k + slope (t - t_k)``.

        0 for the zero-order hold; the ramp hold keeps its rise ``delta_k = slope h`` as the last filter state.
        """
        return float(self.z[-1]) / self.h if self.bank.ramp else 0.0

    @property
    def theta_names(self) -> list[str]:
        """Names of the entries of ``theta`` (e.g. ``theta_1.0``), length ``n_theta``."""
        return self.bank.names

    @property
    def needs_x(self) -> bool:
        """True when the scheme needs the follower's state ``x`` (state feedback)."""
        return uses_state_feedback(self.scheme)

    @property
    def needs_x_m(self) -> bool:
        """True when the scheme needs the leader's state ``x_m`` (the ``x_m`` schemes)."""
        return uses_leader_state(self.scheme)

    @property
    def needs_y_0(self) -> bool:
        """True when the scheme needs the follower's partial state ``y_0 = C_0 x`` (partial-state schemes)."""
        return self.n_0 > 0

    @property
    def needs_y_m0(self) -> bool:
        """True when the scheme needs the leader's partial state ``y_m0 = C_m0 x_m`` (``ps_ym0``)."""
        return self.n_m0 > 0

    @property
    def e(self) -> float:
        """Tracking error ``e = y - y_m`` of the last sample (rad)."""
        return float(self.diag[kernels.D_E])

    @property
    def epsilon(self) -> float:
        """Estimation error ``epsilon = e + rho xi`` of the last sample, eq. (4.17)."""
        return float(self.diag[kernels.D_EPS])

    @property
    def xi(self) -> float:
        """``xi = theta^T zeta - W_m[theta^T omega]`` of the last sample."""
        return float(self.diag[kernels.D_XI])

    @property
    def m2(self) -> float:
        """Normalisation ``m^2 = 1 + zeta^T zeta + xi^2`` of the last sample."""
        return float(self.diag[kernels.D_M2])

    def step(self, y: float, y_m: float, u_m: float, x=None, x_m=None, adapt: bool = True, y_0=None,
             y_m0=None) -> float:
        """Compute ``u`` for one sample and advance the adaptive laws.

        Parameters
        ----------
        y : float
            Plant output at this sample (rad for the aircraft).
        y_m, u_m : float
            Leader output and input at this sample.
        x : array_like, shape (n,), optional
            Plant state (state-feedback schemes).
        x_m : array_like, shape (n_m,), optional
            Leader state (``x_m`` schemes).
        adapt : bool
            False freezes ``theta`` and ``rho`` for this sample.
        y_0 : array_like, shape (n_0,), optional
            Follower partial state ``C_0 x`` (partial-state schemes).
        y_m0 : array_like, shape (n_m0,), optional
            Leader partial state ``C_m0 x_m`` (``ps_ym0``).

        Returns
        -------
        float
            The control ``u = theta^T omega``.
        """
        meas = self.meas
        meas[0] = u_m
        meas[1] = y
        meas[2] = y_m
        if x is not None:
            meas[3:3 + self.n] = x
        o = 3 + self.n + self.n_m
        if x_m is not None:
            meas[3 + self.n:o] = x_m
        if y_0 is not None:
            meas[o:o + self.n_0] = y_0
        if y_m0 is not None:
            meas[o + self.n_0:] = y_m0
        return self.step_raw(meas, adapt)

    def step_raw(self, meas: np.ndarray, adapt: bool = True, override: float | None = None) -> float:
        """:meth:`step` with the measurement vector ``[u_m, y, y_m, x, x_m, y_0, y_m0]`` already packed.

        ``override``, when given, is the control actually applied instead of
        ``theta^T omega`` (a safe value); the filters of ``u`` then see it.
        Returns the computed ``theta^T omega``.
        """
        u = kernels.controller_step(meas, self.z, self.s_prev, self.s_now, self.theta, self.rho,
                                    self.bank.Dw, self.bank.cv, self.bank.nz, self.bank.nzv, self.Gam, self.P, self.P0,
                                    float(self.gamma),
                                    float(self.sign_kp), self.h, 1 if adapt and self.adaptive else 0, self.mods,
                                    self.omega, self.zeta, self.diag,
                                    0 if override is None else 1, 0.0 if override is None else float(override),
                                    self.work, self.bank.ki, self.kf)
        self.k += 1
        return u


def sampled_loop_radius(ctrl: AdaptiveController, plant: StateSpace, C_0=None, theta=None) -> float:
    """Spectral radius of the follower's sampled closed loop under ``ctrl`` with its ``theta`` frozen.

    The plant sampled under the held ``u`` (or the ramp), the filter bank and the kernel's
    step (the same code as every run) as one linear map of
    ``[x, z, s_{k-1}]``, with the leader's signals zero: they only drive the
    loop, so its stability is the follower's alone.  Below 1 the loop is
    stable (Jacobian by unit vectors; the step is linear in its state).

    Parameters
    ----------
    ctrl : AdaptiveController
        Its scheme, rate, filters and ``theta``; it is not changed.
    plant : StateSpace
        The follower ``(A, b, c)``.
    C_0 : ndarray, shape (n_0, n), optional
        The partial-state sensors (``ps_*`` schemes).
    theta : ndarray, shape (n_theta,), optional
        The estimate to freeze (default ``ctrl.theta``).

    Returns
    -------
    float
    """
    c = _frozen_at(ctrl, ctrl.rate, theta)
    n, Na, ns = plant.n, c.z.size, c.s_prev.size
    if c.bank.ramp:       # the plant under the ramp it is sent: its rise delta_k is the last filter state
        Phi_p, Gam_p, Gam1_p = ramp(plant.A, plant.b.reshape(-1, 1), 1.0 / c.rate)
    else:
        Phi_p, Gam_p = zoh(plant.A, plant.b.reshape(-1, 1), 1.0 / c.rate)
        Gam1_p = np.zeros_like(Gam_p)
    C_0 = None if C_0 is None else np.atleast_2d(np.asarray(C_0, dtype=float))
    J = np.zeros((n + Na + ns, n + Na + ns))
    for j in range(J.shape[0]):
        X = np.zeros(J.shape[0])
        X[j] = 1.0
        x = X[:n]
        c.z[:] = X[n:n + Na]
        c.s_prev[:] = X[n + Na:]
        c.kf[:kernels.N_FIT] = kernels.fit_state()   # the leader's fit sees only these unit vectors: afresh
        # leader signals (u_m, y_m, x_m, y_m0) stay zero: c.meas starts at zero and they are never given
        u = c.step(float(plant.c @ x), 0.0, 0.0, x=x, y_0=None if C_0 is None else C_0 @ x, adapt=False)
        J[:n, j] = Phi_p @ x + Gam_p[:, 0] * u + Gam1_p[:, 0] * (c.z[-1] if c.bank.ramp else 0.0)
        J[n:n + Na, j] = c.z
        J[n + Na:, j] = c.s_prev
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def check_sampled_loop(ctrl: AdaptiveController, plant: StateSpace, C_0=None,
                       which: str = "this follower's loop", theta=None) -> None:
    """Refuse a rate at which the sampled design's loop is unstable at ``ctrl.theta`` (its ``theta*``).

    :func:`sampled_loop_radius` >= 1 raises :class:`AssumptionError` naming
    the radius and the least stable rate found (up to 20 times higher);
    ``which`` names the loop in the message, ``theta`` (default ``ctrl.theta``) the estimate.
    """
    radius = sampled_loop_radius(ctrl, plant, C_0, theta)
    if radius < 1.0:
        return
    need = None
    for k in range(1, 15):
        rate = ctrl.rate * 1.25 ** k
        if rate > MAX_RATE:
            break
        try:
            stable = sampled_loop_radius(_frozen_at(ctrl, rate, theta), plant, C_0) < 1.0
        except AssumptionError:
            continue
        if stable:
            need = rate
            break
    where = f"rate >= {need:.3g} Hz" if need is not None else "a higher rate"
    design, other = (("design: sampled with u_hold: ramp", "u_hold: zoh") if ctrl.bank.ramp
                     else ("design: sampled", "design: continuous"))
    raise AssumptionError("rate", f"{design} at {ctrl.rate:g} Hz makes {which} unstable (spectral "
                                  f"radius {radius:.4g} at theta*); use {where} or {other}")


def _frozen_at(ctrl: AdaptiveController, rate: float, theta=None) -> AdaptiveController:
    """A new controller like ``ctrl`` at ``rate``, from ``theta`` (default its present estimate), not adapting.

    The robust modifications are dropped: they act on the adaptation only, and a ``theta`` from another
    plant may lie outside their bounds.
    """
    theta = ctrl.theta if theta is None else theta
    return replace(ctrl, rate=rate, theta0=np.array(theta, dtype=float), rho0=float(ctrl.rho[0]), adaptive=False,
                   robust=PAPER)


def nominal_closed_loop(scheme: str, plant: StateSpace, leader: StateSpace, theta: np.ndarray, P_m,
                        Lambda=None, Lambda_e=None, diff_tau=None):
    """Continuous closed loop of the plant and the controller ``u = theta^T omega``.

    The leader is open loop with ``u_m`` as the input, so that the transfer
    function from ``u_m`` to ``e = y - y_m`` is zero exactly when the
    controller with ``theta = theta*`` gives ``y = W_m[r_m] = y_m``.

    Returns
    -------
    (A, B, C) : ndarrays
        ``dX/dt = A X + B u_m``, ``[y, y_m] = C X`` with ``X = [x, x_m, z]``.
    """
    n, n_m = plant.n, leader.n
    bank = build_filter_bank(scheme, n, n_m, P_m, 1.0, Lambda, Lambda_e, diff_tau=diff_tau)
    assert bank.A is not None and bank.B is not None   # the continuous filters are always kept
    N = bank.A.shape[0]
    ns = 5 + n + n_m
    nx = n + n_m + N
    # s = S X + s_um u_m + s_u u, with u = theta^T (Cw z + Dw s) (Dw has no u, v columns)
    S = np.zeros((ns, nx))
    S[CH_Y, :n] = plant.c
    S[CH_YM, n:n + n_m] = leader.c
    S[5:5 + n, :n] = np.eye(n)
    S[5 + n:, n:n + n_m] = np.eye(n_m)
    s_um = np.zeros(ns)
    s_um[CH_UM] = 1.0
    Kx = theta @ bank.Dw @ S
    Kx[n + n_m:] += theta @ bank.Cw
    ku = float(theta @ bank.Dw @ s_um)       # u = Kx X + ku u_m
    s_u = np.zeros(ns)
    s_u[CH_U] = s_u[CH_V] = 1.0
    A = np.zeros((nx, nx))
    B = np.zeros(nx)
    A[:n, :n] = plant.A
    A[:n] += np.outer(plant.b, Kx)
    B[:n] = plant.b * ku
    A[n:n + n_m, n:n + n_m] = leader.A
    B[n:n + n_m] = leader.b
    Sfull = S + np.outer(s_u, Kx)
    A[n + n_m:, n + n_m:] = bank.A
    A[n + n_m:] += bank.B @ Sfull
    B[n + n_m:] = bank.B @ (s_um + s_u * ku)
    C = np.zeros((2, nx))
    C[0, :n] = plant.c
    C[1, n:n + n_m] = leader.c
    return A, B, C
