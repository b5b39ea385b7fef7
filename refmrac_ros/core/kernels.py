"""Compiled per-sample step functions: the one implementation of the maths.

The offline simulator calls these from a compiled loop; the ROS nodes call
them once per received sample through the thin wrappers in
:mod:`refmrac_ros.core.controller` and :mod:`refmrac_ros.core.systems`.
All arrays are float64 and are updated in place.

Signal vector layout of the controller (``s``, length ``5 + n + n_m + n_0 + n_m0``)::

    s = [u, v, u_m, y, y_m, x (n), x_m (n_m), y_0 (n_0), y_m0 (n_m0)]

(``y_0 = C_0 x`` and ``y_m0 = C_m0 x_m`` are the partial states of the
partial-state schemes; ``n_0 = n_m0 = 0`` for the others.)

``u`` is the control applied, ``v = theta^T omega`` the value fed to
``W_m(s)[theta^T omega]`` (the same as ``u`` unless the output is overridden).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core.cpu import CPUTargetOptions
from numba.extending import intrinsic

#: Options of every compiled kernel. The kernels allocate nothing (callers own every array, scratch
#: included), so they run without numba's reference counting: its atomic increments and decrements
#: of each array argument on every branch of the step cost a third of a sample's time (measured:
#: 930 -> 590 ns per Figure 1 step). Inlining (``inline="always"``) makes one function of a step. numpy's error
#: model divides as IEEE 754 does, without a check for a zero divisor before each division (the steps guard
#: non-finite values themselves): both designs 0.3 to 0.5 % faster, the same results.
KERNEL_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy"}
if hasattr(CPUTargetOptions, "_nrt"):      # numba's switch for its runtime; without it, the same kernels, slower
    KERNEL_OPTIONS["_nrt"] = False


def kernel(fn=None, *, inline: bool = True):
    """``numba.njit`` with :data:`KERNEL_OPTIONS` (and inlined into its callers unless ``inline=False``)."""
    opts = dict(KERNEL_OPTIONS, inline="always") if inline else KERNEL_OPTIONS
    if fn is None:
        return njit(**opts)
    return njit(**opts)(fn)

#: The products' four accumulators (:func:`_sliced`) as one vector: numba's compiler left them in four scalar registers
#: (``vmulsd``/``vaddsd``), so :func:`_madd4` and :func:`_madd4_pair` spell the vector operations out.
_V4 = ir.VectorType(ir.DoubleType(), 4)
_I32 = ir.IntType(32)


def _vector(builder, values):
    """Four doubles as one ``<4 x double>``."""
    out = ir.Constant(_V4, None)
    for k, v in enumerate(values):
        out = builder.insert_element(out, v, ir.Constant(_I32, k))
    return out


def _load4(context, builder, arr_type, arr, at):
    """``arr[at:at + 4]`` (a contiguous float64 array) as one ``<4 x double>`` load."""
    data = context.make_array(arr_type)(context, builder, arr).data
    return builder.load(builder.bitcast(builder.gep(data, [at]), _V4.as_pointer()), align=8)


def _broadcast(builder, x):
    """``x`` in all four lanes."""
    one = builder.insert_element(ir.Constant(_V4, None), x, ir.Constant(_I32, 0))
    return builder.shuffle_vector(one, ir.Constant(_V4, None), ir.Constant(ir.VectorType(_I32, 4), [0, 0, 0, 0]))


def _lanes(context, builder, tup, vec):
    """A ``<4 x double>`` as a tuple of four floats."""
    return context.make_tuple(builder, tup, [builder.extract_element(vec, ir.Constant(_I32, k)) for k in range(4)])


def _contiguous_f8(vals) -> bool:
    return isinstance(vals, types.Array) and vals.dtype == types.float64 and vals.ndim == 1 and vals.layout == "C"


#: The four accumulators' type: what :func:`_madd4` and :func:`_madd4_pair` take and return.
_ACC = types.UniTuple(types.float64, 4)


def _scaled(context, builder, signature, args, at, x):
    """``vals[args[at]:args[at] + 4] * args[x]`` (``vals`` the intrinsic's fifth argument) as one vector product."""
    return builder.fmul(_load4(context, builder, signature.args[4], args[4], args[at]), _broadcast(builder, args[x]))


def _madd4_typed(typingctx, a0, a1, a2, a3, vals, at, x):
    """``a_k + vals[at + k] * x``, ``k = 0 .. 3``, as one vector product and one vector sum.

    Each lane rounds as the scalar ``a_k += vals[at + k] * x`` does (a product, then a sum, nothing fused), so the
    products are bit for bit what they were with four scalar accumulators.
    """
    if not _contiguous_f8(vals):
        return None
    sig = _ACC(types.float64, types.float64, types.float64, types.float64, vals, types.uint64, types.float64)

    def codegen(context, builder, signature, args):
        acc = builder.fadd(_vector(builder, args[:4]), _scaled(context, builder, signature, args, 5, 6))
        return _lanes(context, builder, _ACC, acc)
    return sig, codegen


#: Called as ``_madd4(a0, a1, a2, a3, vals, at, x)`` in compiled code (numba's intrinsic: ``typingctx`` is its own).
_madd4: Any = intrinsic(_madd4_typed)


def _madd4_pair_typed(typingctx, a0, a1, a2, a3, vals, at, x, at2, y):
    """``a_k + (vals[at + k] * x + vals[at2 + k] * y)``, ``k = 0 .. 3``, rounding as that scalar sum does."""
    if not _contiguous_f8(vals):
        return None
    sig = _ACC(types.float64, types.float64, types.float64, types.float64, vals, types.uint64, types.float64,
               types.uint64, types.float64)

    def codegen(context, builder, signature, args):
        both = builder.fadd(_scaled(context, builder, signature, args, 5, 6),
                            _scaled(context, builder, signature, args, 7, 8))
        return _lanes(context, builder, _ACC, builder.fadd(_vector(builder, args[:4]), both))
    return sig, codegen


#: Called as ``_madd4_pair(a0, a1, a2, a3, vals, at, x, at2, y)`` in compiled code.
_madd4_pair: Any = intrinsic(_madd4_pair_typed)


#: Indices into the controller's diagnostics vector.
D_E, D_EPS, D_XI, D_M2, D_U, D_V, D_WV = range(7)
N_DIAG = 7
#: Indices into the robust-modification vector ``mods`` (all zero = the paper's laws;
#: see :mod:`refmrac_ros.core.robust` for the formulas).
M_THETA_MAX, M_RHO_MIN, M_RHO_MAX, M_SIGMA, M_SIGMA_M0, M_SIGMA_M0_RHO, M_DEADZONE = range(7)
#: The adaptive law and its discretisation (see :mod:`refmrac_ros.core.laws`): ``M_LAW`` 0 gradient,
#: 1 least squares; ``M_KBAR`` > 0 takes the implicit theta step with that bound on ``|k_p|``;
#: ``M_RHO_IMPLICIT`` 1 takes the implicit rho step; ``M_RESET`` the covariance-resetting
#: threshold on ``psi^T P psi / psi^T P(0) psi``; ``M_FORGET`` the forgetting rate (1/s), active while
#: ``trace P < M_PMAX``.
#: ``M_LS_OFFSET`` the constant ``c`` of least squares' measurement variance ``(m^2 + c) / h`` (the declared noise
#: over the relative error the law assumes, squared; 0 for clean data).
M_LAW, M_KBAR, M_RHO_IMPLICIT, M_RESET, M_FORGET, M_PMAX, M_LS_OFFSET = range(7, 14)
#: ``M_GAMMA_DIAGONAL`` 1 declares ``Gamma`` diagonal (the usual ``gamma I`` or a per-parameter scaling):
#: the gradient step then skips the n_theta^2 - n_theta zero products, with the same result. 0, the
#: default, always takes the full product.
M_GAMMA_DIAGONAL = 14
N_MODS = 15
#: The sampled design (:mod:`refmrac_ros.core.sampled`): the bound on ``theta^T d`` (``d``: how its
#: ``omega_hat`` depends on the ``u`` it sets, ``O(h)``; at ``theta*`` below 0.16 on every studied case at
#: 10 Hz) above which :func:`controller_step` takes ``u_{k-1}`` for the coming ``u`` instead of dividing
#: by ``1 - theta^T d``.
MAX_U_COUPLING = 0.5


@kernel
def lti_output(x, c):
    """``y = c x``."""
    acc = 0.0
    for i in range(x.shape[0]):
        acc += c[i] * x[i]
    return acc


@kernel
def lti_advance(x, Phi, Gam, u, tmp):
    """Exact ZOH step ``x <- Phi x + Gamma u`` (in place; ``tmp``, shape (n,) or longer, is scratch).

    Callers own the scratch array: an allocation per step would cost more than a small model's step.
    """
    lti_advance_ramp(x, Phi, Gam, Gam, u, 0.0, tmp)


@kernel
def lti_advance_ramp(x, Phi, Gam, Gam1, u, delta, tmp):
    """Exact step under the ramp ``u + delta (t - t_k) / h``: ``x <- Phi x + Gamma u + Gamma_1 delta`` (in place).

    ``delta = 0`` is the ZOH step's arithmetic exactly (``Gamma_1`` is not read).
    """
    n = x.shape[0]
    for i in range(n):
        acc = Gam[i] * u
        if delta != 0.0:
            acc += Gam1[i] * delta
        for j in range(n):
            acc += Phi[i, j] * x[j]
        tmp[i] = acc
    for i in range(n):
        x[i] = tmp[i]


@kernel(inline=False)
def output_peak(Phi, Gam, c, x, v, tmp):
    """``max_k |c x_k|`` of ``x_(k+1) = Phi x_k + Gam v_k`` from ``x_0 = x`` (overwritten), ``k < v.size``
    (``tmp``: scratch of ``x``'s size).
    """
    peak = 0.0
    for k in range(v.shape[0]):
        y = abs(lti_output(x, c))
        if y > peak:
            peak = y
        lti_advance(x, Phi, Gam, v[k], tmp)
    return peak


@kernel
def leader_input(x_m, k_1m, v_m):
    """Leader's own loop ``u_m = k_1m^T x_m + v_m`` (eq. (6.5))."""
    return lti_output(x_m, k_1m) + v_m


def work_size(N: int, n_theta: int) -> int:
    """Length of :func:`controller_step`'s scratch array for ``N`` filter states and ``n_theta`` parameters
    (the regressor rows, up to ``2 n_theta`` of them, after the ``6 (n_theta + 1)`` the other steps use).
    """
    return max(N, 6 * (n_theta + 1) + 2 * n_theta)


#: Length of the leader fit's state (:func:`_fit_leader`): ``[f, g, P_00, P_01, P_11, samples, b_m]``.
N_FIT = 7
#: The fit's initial covariance: a prior so weak that the first samples decide.
FIT_P0 = 1e6


def fit_state() -> np.ndarray:
    """A fresh state for :func:`_fit_leader` (no samples yet)."""
    f = np.zeros(N_FIT)
    f[2] = f[4] = FIT_P0
    return f


@kernel
def controller_step(meas, z, s_prev, s_now, theta, rho, Dw, cv, nz, nzv,
                    Gam, P, P0, gam, sgn, h, adapt, mods, omega, zeta, diag, override, u_safe, work,
                    ki, kf):
    """One sample of the unified adaptive controller (Section 5).

    Parameters
    ----------
    meas : ndarray, shape (3 + n + n_m + n_0 + n_m0,)
        ``[u_m, y, y_m, x, x_m, y_0, y_m0]`` at this sample (rad, rad, ...).
    z : ndarray, shape (N,)
        Filter-bank state (``omega`` filters, ``zeta = W_m[omega]``,
        ``W_m[theta^T omega]``), advanced to this sample in place.
    s_prev, s_now : ndarray, shape (5 + n + n_m,)
        Signal vectors of the previous and this sample.
    theta : ndarray, shape (n_theta,)
        Parameter estimate, updated in place by eq. (4.19) (forward Euler).
    rho : ndarray, shape (1,)
        Estimate of ``rho* = k_p``, updated by eq. (4.20).
    Dw : ndarray, shape (n_w, n_s)
        ``omega = Cw z + Dw s`` (``n_w = n_theta``, or ``2 n_theta`` with the ramp hold's moment rows);
        its columns of ``u`` and ``v`` are read directly, everything else through ``nz`` and ``nzv``.
    cv : ndarray, shape (N,)
        ``W_m[theta^T omega] = cv z`` (in the sampled design with a filter of ``u``, ``W_m[u]``: a row of
        that filter's states, :func:`refmrac_ros.core.controller.build_filter_bank`).
    nz : ndarray of int64
        Nonzero patterns of the filter bank's ``Phi``, ``G0|G1``, ``Cw``, ``Cz``, ``Dw``
        (``z_k = Phi z_{k-1} + G0 s_{k-1} + G1 s_k``, ``zeta = Cz z``;
        :func:`refmrac_ros.core.controller.sparsity`); only those terms are
        added, in the order of the dense products, so the result is the same.
    nzv : ndarray, shape (2 nz.size,)
        Their values, aligned with ``nz`` (:func:`refmrac_ros.core.controller.sparse_values`): the
        kernel reads one array in order instead of indexing each matrix by row and column.
    Gam : ndarray, shape (n_theta, n_theta)
        Adaptation gain ``Gamma = Gamma^T > 0`` (gradient law).
    P, P0 : ndarray, shape (n_theta + 1, n_theta + 1)
        Least squares: the covariance of ``[theta; rho]`` (updated in place) and its reset value;
        shape (0, 0) for the gradient law.
    gam : float
        Adaptation gain ``gamma > 0``.
    sgn : float
        ``sign[k_p]``.
    h : float
        Sample period (s).
    adapt : int
        1 to run the adaptive laws, 0 to freeze ``theta`` and ``rho``.
    mods : ndarray, shape (N_MODS,)
        Robust modifications; all zero gives the paper's laws exactly.
    omega, zeta, diag : outputs, filled in place.
    override : int
        1 to apply ``u_safe`` instead of ``theta^T omega`` (the filters of
        ``u`` then see the applied value, ``W_m[theta^T omega]`` the computed one;
        the sampled design's ``W_m[u]``, read off the filter of ``u``, the applied one).
    u_safe : float
    work : ndarray, shape (work_size(N, n_theta),)
        Scratch, overwritten (owned by the caller, so a step allocates nothing).
    ki : ndarray of int64, shape (n_q, 4)
        The ramp hold's slope-jump corrections (``FilterBank.ki``); no rows otherwise.
    kf : ndarray, shape (N_FIT + n_q,)
        The state of the fit of a first-order leader (:func:`_fit_leader`, updated in place when a
        correction needs it), then the corrections' values (``FilterBank.kv``).

    Returns
    -------
    float
        ``u = theta^T omega`` (eq. (4.16)), computed with ``theta`` of this sample.
    """
    for i in range(meas.shape[0]):
        s_now[2 + i] = meas[i]
    s_now[0] = 0.0
    s_now[1] = 0.0
    N = z.shape[0]
    nk = ki.shape[0]
    if nk > 0:
        _fit_leader(kf, ki, s_prev, s_now, h)
    tmp = work
    _sliced(nz, nzv, P_Z, z, s_prev, s_now, tmp, True)      # tmp = Phi z + G0 s_prev + G1 s_now
    n_rows = nz[N_ROWS]
    late = n_rows < N                  # the sampled held design: its history shifts after the regressor (below)
    if not late:
        _copies(nz, z, s_prev, s_now, tmp)
    if nk > 0:
        _kinks_update(tmp, z, s_prev, rho, theta, ki, kf)
    for i in range(n_rows):
        z[i] = tmp[i]
    nt = theta.shape[0]
    nw = Dw.shape[0]                   # n_theta, or 2 n_theta for the ramp hold (mean rows, then moment rows)
    if nk > 0:
        _kinks_predict(work, nw, z, s_now, rho, theta, ki, kf)
    rows = work[regressor_offset(nt):regressor_offset(nt) + nw]
    _sliced(nz, nzv, P_W, z, s_now, s_prev, rows, late)    # the regressor rows Cw z + Dw s (+ Dp s_prev)
    if late:
        _copies(nz, z, s_prev, s_now, z)   # in place: the copies from z by descending row, then those from s_prev
    _sliced(nz, nzv, P_CZ, z, z, z, zeta, False)
    u = 0.0
    du = 0.0
    dr = 0.0
    tz = 0.0
    zz = 0.0
    o = nz[N_DUV]
    coupled = nz[o] > 0                # the sampled design's regressor has a coefficient of the u it sets
    ramp = nw > nt
    if nk == 0 and not ramp:
        # The held designs.  The sampled design's omega_hat depends on the u it sets (its prediction over the coming
        # period holds u_k): u = theta^T (omega_0 + d u), solved exactly, d = O(h) (Dw's column of u).  Only the rows
        # from the first to the last with a coefficient are summed and corrected: the others would add exact zeros.
        # Far from theta* (theta^T d above MAX_U_COUPLING) the last u stands in for the coming one.  The continuous
        # design has d = 0.
        r0 = nz[o + 1] if coupled else 0
        r1 = nz[o + nz[o]] + 1 if coupled else 0
        for i in range(U(r0), U(r1)):     # unsigned: no negative index to wrap around (see _sliced)
            du += theta[i] * Dw[i, U(0)]
        for i in range(nt):
            acc = rows[i]
            accz = zeta[i]
            omega[i] = acc
            u += theta[i] * acc
            tz += theta[i] * accz
            zz += accz * accz
        if coupled:
            u_pred = u / (1.0 - du) if du < MAX_U_COUPLING else s_prev[0]
            for i in range(U(r0), U(r1)):
                omega[i] = rows[i] + Dw[i, U(0)] * u_pred
            u = u_pred if du < MAX_U_COUPLING else u + du * u_pred
    else:
        # The ramp hold: theta^T d_u and theta^T d_r (Dw's columns of u and of the rise) summed with theta^T omega_0;
        # with slope-jump corrections (nk > 0) the coefficients come with the corrections' terms.
        for i in range(nt):
            acc = rows[i]
            if nk == 0:
                du += theta[i] * Dw[i, 0]
                dr += theta[i] * Dw[i, 1]
            else:
                cu, cr = _u_coefficients(Dw, i, theta[i])
                acc += work[i]
                cu += theta[i] * work[nw + i]
                cr += theta[i] * work[2 * nw + i]
                du += cu
                dr += cr
            accz = zeta[i]
            omega[i] = acc
            u += theta[i] * acc
            tz += theta[i] * accz
            zz += accz * accz
        u = _ramp_solve(rows, s_prev, z, theta, Dw, u, du, dr, omega, work, nk)
    wv1 = work[regressor_offset(nt):regressor_offset(nt) + 1]
    _sliced(nz, nzv, P_CV, z, z, z, wv1, False)
    wv = wv1[0]
    e = s_now[3] - s_now[4]
    xi = tz - wv                      # xi = theta^T zeta - W_m[theta^T omega]
    eps = e + rho[0] * xi             # eq. (4.17)
    m2 = 1.0 + zz + xi * xi
    diag[D_E] = e
    diag[D_EPS] = eps
    diag[D_XI] = xi
    diag[D_M2] = m2
    applied = u_safe if override else u
    finite = np.isfinite(u)
    if nw > nt and (override or not finite):
        z[N - 1] = 0.0                 # a safe or held value is applied without a ramp
    diag[D_U] = applied
    diag[D_V] = u
    diag[D_WV] = wv
    if adapt and finite:
        _adapt(theta, rho, zeta, eps, xi, m2, Gam, P, P0, gam, sgn, h, mods, work)
    s_now[0] = applied
    s_now[1] = u if finite else applied  # never feed a non-finite value to the filters
    for i in range(s_now.shape[0]):
        s_prev[i] = s_now[i]
    return u


#: Where :func:`refmrac_ros.core.controller.sparsity` puts the tables of the filter bank's four products (``Phi`` with
#: ``G0, G1``; ``Cw`` with ``Dw``; ``Cz``; ``cv``), the rows of ``Dw`` with a coefficient of ``u`` or of ``v``, and
#: the rows of the first product that copy one entry (:func:`_copies`), and how many of the update's rows the kernel moves
#: to ``z`` before the regressor (fewer than all when the copies come after it).
P_Z, P_W, P_CZ, P_CV, N_DUV, N_COPY, N_ROWS = range(7)


@kernel
def _copies(nz, z, s_prev, s_now, out):
    """The update's rows that copy one entry of ``z``, ``s_prev`` or ``s_now`` (the sampled design's shift register
    of past samples; :func:`refmrac_ros.core.controller.copy_rows`), written to ``out``: one loop per source, so
    that no copy waits on a branch.
    """
    o = U(nz[N_COPY])
    q = o + THREE
    q = _copy_from(nz, q, nz[o], z, out)
    q = _copy_from(nz, q, nz[o + ONE], s_prev, out)
    _copy_from(nz, q, nz[o + TWO], s_now, out)


@kernel
def _copy_from(nz, q, count, x, out):
    """``out[row] = x[index]`` for the ``count`` pairs ``(row, index)`` from ``nz[q]`` on; returns where they end."""
    for _ in range(count):
        out[U(nz[q])] = x[U(nz[q + ONE])]
        q += TWO
    return q


@kernel
def regressor_offset(n_theta):
    """Where the regressor rows start in :func:`controller_step`'s scratch (after what the slope-jump corrections use)."""
    return 6 * (n_theta + 1)


@kernel
def _sliced(nz, nzv, p, z, s1, s2, out, pair):
    """The rows of product ``p``, ``A z + B s1`` (or ``A z + B s1 + C s2`` when ``pair``), written to ``out``.

    A slice of two to four rows accumulates in four scalars.  Every row adds its terms of ``z``, then those of the
    signals (``B`` and ``C``'s two terms of a column added together first), in ascending column order, so the sums
    are bit for bit those of row-by-row products.  The indices are unsigned (:data:`U`): numba then has no negative
    index to wrap around, which made the loops a third slower (measured: 120 -> 78 ns for 72 columns).
    """
    o = nz[p]
    L = U(4 * nz.shape[0])
    for g in range(nz[o]):
        b = o + 1 + 6 * g
        r0 = nz[b]
        nr = nz[b + 1]
        if nr == 1:                    # one row: a plain dot product
            acc = 0.0
            for q in range(U(nz[b + 2]), U(nz[b + 3])):
                acc += nzv[FOUR * q] * z[U(nz[q])]
            for q in range(U(nz[b + 4]), U(nz[b + 5])):
                j = U(nz[q])
                if pair:
                    acc += nzv[FOUR * q] * s1[j] + nzv[L + FOUR * q] * s2[j]
                else:
                    acc += nzv[FOUR * q] * s1[j]
            out[r0] = acc
            continue
        a0, a1, a2, a3 = _slice_terms(nz, nzv, nz[b + 2], nz[b + 3], z, 0.0, 0.0, 0.0, 0.0)
        if pair:
            for q in range(U(nz[b + 4]), U(nz[b + 5])):
                j = U(nz[q])
                xj = s1[j]
                yj = s2[j]
                v = FOUR * q
                w = L + v
                a0, a1, a2, a3 = _madd4_pair(a0, a1, a2, a3, nzv, v, xj, w, yj)
        else:
            a0, a1, a2, a3 = _slice_terms(nz, nzv, nz[b + 4], nz[b + 5], s1, a0, a1, a2, a3)
        _set_slice_rows(out, r0, nr, a0, a1, a2, a3)


#: Unsigned index type of the products' loops (:func:`_sliced`), and its constants: arithmetic that mixes it
#: with a signed integer would give a float.
U = np.uint64
ONE, TWO, THREE, FOUR = U(1), U(2), U(3), U(4)


@kernel
def _slice_terms(nz, nzv, q0, q1, x, a0, a1, a2, a3):
    """The four accumulators of a slice plus its terms of the columns ``nz[q0:q1]`` of ``x``, in that order."""
    for q in range(U(q0), U(q1)):
        a0, a1, a2, a3 = _madd4(a0, a1, a2, a3, nzv, FOUR * q, x[U(nz[q])])
    return a0, a1, a2, a3


@kernel
def _set_slice_rows(out, r0, nr, a0, a1, a2, a3):
    """Write the ``nr`` (2 to 4) rows of a slice to ``out``."""
    out[r0] = a0
    out[r0 + 1] = a1
    if nr > 2:
        out[r0 + 2] = a2
    if nr > 3:
        out[r0 + 3] = a3


@kernel
def _u_coefficients(Dw, r, theta_i):
    """``theta_i`` times row ``r``'s coefficients of ``u`` and of the ramp's rise (``Dw``'s columns of ``u`` and
    ``v``; 0 where there is none).

    These are the sampled design's coefficients of the ``u_k`` (and, with the ramp hold, the ``delta_k``) being
    set; ``s_now[0] = s_now[1] = 0`` while the step predicts, so they add nothing to the row itself.  The continuous
    design has neither column.
    """
    d0 = Dw[r, 0]
    d1 = Dw[r, 1]
    return (theta_i * d0 if d0 != 0.0 else 0.0), (theta_i * d1 if d1 != 0.0 else 0.0)


#: The ramp hold: the least determinant of its 2 x 2 solve (1 at ``theta*`` up to ``O(h)``) below which
#: :func:`_ramp_solve` continues the last ramp's end value, held, instead of solving.
MIN_RAMP_DET = 0.5


@kernel
def _ramp_solve(rows, s_prev, z, theta, Dw, mean0, du, dr, omega, work, nk):
    """``(u_k, delta_k)`` of the ramp hold ``u(t) = u_k + delta_k (t - t_k) / h`` (:func:`~refmrac_ros.core.sampled.ramp_maps`).

    The mean and the scaled first moment of ``v = theta^T omega`` predicted over the coming period are
    affine in ``(u_k, delta_k)``; the ramp matches both::

        (1 - theta^T d_u) u_k + (1/2 - theta^T d_r) delta_k = theta^T omega_bar_0
        -theta^T e_u u_k + (1 - theta^T e_r) delta_k = theta^T omega_1_0

    ``rows``: the regressor rows ``Cw z + Dw s`` (mean rows, then moment rows); ``mean0``, ``du``, ``dr``: the
    first equation's terms, from the mean rows.  ``delta_k``
    is written to ``z[-1]`` (which holds ``delta_{k-1}`` until then), ``omega`` gets the mean regressor
    at the solution, and ``u_k`` is returned.  Far from ``theta*`` (``theta^T d_u`` above
    :data:`MAX_U_COUPLING` or the determinant below :data:`MIN_RAMP_DET`) the last ramp's end value is
    held.  With ``nk`` slope-jump corrections, ``work`` holds their row terms (:func:`_kinks_predict`).
    """
    nt = theta.shape[0]
    nw = 2 * nt
    R = z.shape[0] - 1
    mom = 0.0
    mu = 0.0
    mr = 0.0
    for i in range(nt):
        acc = rows[nt + i]
        if nk == 0:                    # as in controller_step: the rows without a coefficient add exact zeros
            mu += theta[i] * Dw[nt + i, 0]
            mr += theta[i] * Dw[nt + i, 1]
        else:
            cu, cr = _u_coefficients(Dw, nt + i, theta[i])
            acc += work[nt + i]
            cu += theta[i] * work[nw + nt + i]
            cr += theta[i] * work[2 * nw + nt + i]
            mu += cu
            mr += cr
        mom += theta[i] * acc
    a11 = 1.0 - du
    a12 = 0.5 - dr
    a22 = 1.0 - mr
    det = a11 * a22 + a12 * mu
    if du < MAX_U_COUPLING and det > MIN_RAMP_DET:
        u_k = (mean0 * a22 - a12 * mom) / det
        delta = (a11 * mom + mu * mean0) / det
    else:
        u_k = s_prev[0] + z[R]
        delta = 0.0
    if nk > 0:
        for i in range(nt):
            du_i = Dw[i, 0] + work[nw + i]
            dr_i = Dw[i, 1] + work[2 * nw + i]
            omega[i] += du_i * u_k + dr_i * delta
    else:
        for i in range(nt):            # every row in one pass: a row without a coefficient adds 0
            omega[i] += (Dw[i, 0] + 0.0) * u_k + (Dw[i, 1] + 0.0) * delta
    z[R] = delta
    return u_k


@kernel
def _kappas(rho, theta, kf):
    """The slope jumps' coefficients by source: ``rho`` (0), the fitted leader's ``b_m`` (1), and ``rho`` times the
    last entry of ``theta``, the direct term in ``u_m`` (2).
    """
    return rho[0], kf[6], rho[0] * theta[theta.shape[0] - 1]


@kernel
def _pick(kind, k0, k1, k2):
    return k0 if kind == 0 else (k1 if kind == 1 else k2)


@kernel(inline=False)
def _kinks_update(tmp, z, s_prev, rho, theta, ki, kf):
    """Add the slope-jump corrections to the update ``tmp`` of the filter states (``FilterBank.Ku``)."""
    N = z.shape[0]
    k0, k1, k2 = _kappas(rho, theta, kf)
    for q in range(ki.shape[0]):
        if ki[q, 1] != 0:
            continue
        col = ki[q, 3]
        src = z[col] if col < N else s_prev[col - N]
        tmp[ki[q, 2]] += _pick(ki[q, 0], k0, k1, k2) * kf[N_FIT + q] * src


@kernel(inline=False)
def _kinks_predict(work, nw, z, s_now, rho, theta, ki, kf):
    """The slope-jump corrections of the regressor rows (``FilterBank.Kp``) into ``work``.

    ``work[r]``: the row's value; ``work[nw + r]``, ``work[2 nw + r]``: its coefficients of ``u_k`` and
    ``delta_k`` (the columns of ``u`` and ``v``, as in :func:`_u_coefficients`).
    """
    N = z.shape[0]
    k0, k1, k2 = _kappas(rho, theta, kf)
    for r in range(3 * nw):
        work[r] = 0.0
    for q in range(ki.shape[0]):
        if ki[q, 1] != 1:
            continue
        r = ki[q, 2]
        col = ki[q, 3]
        val = _pick(ki[q, 0], k0, k1, k2) * kf[N_FIT + q]
        if col < N:
            work[r] += val * z[col]
        elif col == N:
            work[nw + r] += val
        elif col == N + 1:
            work[2 * nw + r] += val
        else:
            work[r] += val * s_now[col - N]


@kernel(inline=False)
def _fit_leader(fit, ki, s_prev, s_now, h):
    """One recursive least-squares step of a first-order leader's sampled model, and its ``b_m``.

    ``x_m(k) = f x_m(k-1) + g u_m(k-1)`` is exact (the leader holds ``u_m``), so ``f = e^{a_m h}``,
    ``g = (f - 1) b_m / a_m`` and ``b_m = g ln(f) / (h (f - 1))`` (``g / h`` as ``f -> 1``).  ``fit[6]``
    holds ``b_m``, 0 until two samples have been fitted or when the fit gives no finite value.  The first row
    of ``ki``, when its phase is 2, names the channel of ``x_m``; otherwise no leader is fitted.
    """
    if ki[0, 1] == 2:
        ch = ki[0, 2]
        a = s_prev[ch]
        b = s_prev[2]                     # u_m(k-1)
        if a != 0.0 or b != 0.0:
            p0 = fit[2] * a + fit[3] * b
            p1 = fit[3] * a + fit[4] * b
            den = 1.0 + a * p0 + b * p1
            g0 = p0 / den
            g1 = p1 / den
            err = s_now[ch] - fit[0] * a - fit[1] * b
            fit[0] += g0 * err
            fit[1] += g1 * err
            fit[2] -= g0 * p0
            fit[3] -= g0 * p1
            fit[4] -= g1 * p1
            fit[5] += 1.0
        f = fit[0]
        bm = 0.0
        if fit[5] >= 2.0 and f > 0.0:
            bm = fit[1] * np.log(f) / (h * (f - 1.0)) if abs(f - 1.0) > 1e-12 else fit[1] / h
        fit[6] = bm if np.isfinite(bm) else 0.0


@kernel
def _switching_sigma(norm, sigma0, M0):
    """Switching sigma of :mod:`refmrac_ros.core.robust` for an estimate of size ``norm``."""
    if norm > 2.0 * M0:
        return sigma0
    if norm > M0:
        return sigma0 * (norm / M0 - 1.0)
    return 0.0


@kernel
def _adapt(theta, rho, zeta, eps, xi, m2, Gam, P, P0, gam, sgn, h, mods, work):
    """Adaptive laws (4.19)-(4.20) by forward Euler, with the optional robust modifications.

    ``work``: scratch of at least ``4 (n_theta + 1)`` entries.

    With ``mods`` all zero every branch below is skipped and the arithmetic
    is exactly the paper's laws (the zero leakage terms add exact zeros).
    Least squares (:func:`_adapt_ls`) and the implicit steps are described in
    :mod:`refmrac_ros.core.laws`.
    """
    if mods[M_LAW] == 1.0:
        _adapt_ls(theta, rho, zeta, eps, xi, m2, P, P0, sgn, h, mods, work)
        return
    nt = theta.shape[0]
    kbar = mods[M_KBAR]
    active, e_eff = _dead_zone(eps, m2, mods[M_DEADZONE])
    if not active:
        return
    den = m2
    if kbar > 0.0:                     # implicit step: h k_bar lambda_max(Gamma) > 1
        den = m2 + h * kbar * _quad(Gam, zeta)
    f = e_eff / den
    sig, sig_rho = _sigmas(theta, rho, mods)
    dth = work[:nt]
    if mods[M_GAMMA_DIAGONAL] == 1.0:
        for i in range(nt):
            dth[i] = -h * (Gam[i, i] * (sgn * zeta[i] * f + sig * theta[i]))
    else:
        for i in range(nt):
            acc = 0.0
            for j in range(nt):
                acc += Gam[i, j] * (sgn * zeta[j] * f + sig * theta[j])
            dth[i] = -h * acc
    _step_theta(theta, dth, Gam, mods, work[nt:2 * nt])
    f_rho = e_eff / m2 if mods[M_RHO_IMPLICIT] == 0.0 else e_eff / (m2 + h * gam * xi * xi)
    drho = -h * gam * (xi * f_rho + sig_rho * rho[0])
    _step_rho(rho, drho, sgn, mods)


@kernel
def _quad(A, x):
    """``x^T A x``."""
    q = 0.0
    for i in range(x.shape[0]):
        acc = 0.0
        for j in range(x.shape[0]):
            acc += A[i, j] * x[j]
        q += x[i] * acc
    return q


@kernel
def _dead_zone(eps, m2, g0):
    """Relative dead zone: ``(False, 0)`` while ``|epsilon| <= g0 m``, else ``(True, epsilon`` moved in by ``g0 m)``."""
    if g0 > 0.0:
        m = np.sqrt(m2)
        if abs(eps) <= g0 * m:
            return False, 0.0
        return True, eps - g0 * m * np.sign(eps)
    return True, eps


@kernel
def _sigmas(theta, rho, mods):
    """Switching-sigma leakage rates of ``theta`` and ``rho`` (0 when off)."""
    if mods[M_SIGMA] > 0.0:
        return (_switching_sigma(np.sqrt(np.dot(theta, theta)), mods[M_SIGMA], mods[M_SIGMA_M0]),
                _switching_sigma(abs(rho[0]), mods[M_SIGMA], mods[M_SIGMA_M0_RHO]))
    return 0.0, 0.0


@kernel
def _step_theta(theta, dth, G, mods, scratch):
    """``theta += dth``, projected onto ``||theta|| <= theta_max`` in the metric ``G`` when set
    (``scratch``: ``n_theta`` entries the projection may overwrite).
    """
    tmax = mods[M_THETA_MAX]
    if tmax > 0.0:
        _project_ball(theta, dth, G, tmax, scratch)
    _add_on_ball(theta, dth, tmax)


@kernel
def _add_on_ball(theta, dth, tmax):
    """``theta += dth``, then back onto ``||theta|| <= tmax`` (the closest point) when ``tmax > 0``: the projected
    step may leave the ball by its curvature.
    """
    nt = theta.shape[0]
    for i in range(nt):
        theta[i] += dth[i]
    if tmax > 0.0:
        nrm = np.sqrt(np.dot(theta, theta))
        if nrm > tmax:
            for i in range(nt):
                theta[i] *= tmax / nrm


@kernel
def _step_rho(rho, drho, sgn, mods):
    """``rho += drho``, held inside ``[rho_min, rho_max]`` (in ``sign[k_p] rho``) when set."""
    rmin = mods[M_RHO_MIN]
    rmax = mods[M_RHO_MAX]
    if rmin > 0.0 or rmax > 0.0:
        r = sgn * rho[0]
        dr = sgn * drho
        if (rmin > 0.0 and r <= rmin and dr < 0.0) or (rmax > 0.0 and r >= rmax and dr > 0.0):
            drho = 0.0        # the update points out of [rho_min, rho_max]: hold
        r = sgn * (rho[0] + drho)
        if rmin > 0.0 and r < rmin:
            drho = sgn * rmin - rho[0]
        elif rmax > 0.0 and r > rmax:
            drho = sgn * rmax - rho[0]
    rho[0] += drho


@kernel
def _adapt_ls(theta, rho, zeta, eps, xi, m2, P, P0, sgn, h, mods, work):
    """Normalised least squares on ``beta = [rho theta; rho]`` (see :mod:`refmrac_ros.core.laws`).

    ``e = phi^T beta* `` with ``phi = [-zeta; W_m[u]]`` and ``beta* = [rho* theta*; rho*]`` is the
    error equation (4.16) written linearly (``W_m[u] = theta^T zeta - xi``), and its prediction error
    is the paper's ``epsilon = e + rho xi = e - phi^T beta``.  One step is exact recursive least
    squares with the measurement variance ``m^2 / h``, on the covariance held as ``P = U D U^T``
    (Bierman's UD factors: ``P``'s diagonal holds ``D``, its strict upper triangle ``U``), so ``P``
    stays symmetric positive definite whatever its range::

        K = P phi / (m^2 / h + phi^T P phi),   beta <- beta + K epsilon,   P <- P - K phi^T P

    then ``rho = beta_rho`` is projected, in ``P``'s metric, onto ``sign[k_p] rho >= rho_min``
    (and ``<= rho_max``), and ``theta = beta_theta / rho``.
    """
    nt = theta.shape[0]
    active, e_eff = _dead_zone(eps, m2, mods[M_DEADZONE])
    if not active:
        return
    n1 = nt + 1
    r = rho[0]
    phi = work[:n1]
    bt = work[n1:2 * n1]
    b = work[2 * n1:3 * n1]
    tz = 0.0
    for i in range(nt):
        tz += theta[i] * zeta[i]
        phi[i] = -zeta[i]
        bt[i] = r * theta[i]
    phi[nt] = tz - xi                  # W_m[u]
    bt[nt] = r
    R = (m2 + mods[M_LS_OFFSET]) / h
    alpha = R
    for j in range(n1):                # Bierman's measurement update of U and D, column by column
        f = phi[j]                     # f_j = (U^T phi)_j: column j of U, before this step changes it
        for i in range(j):
            f += P[i, j] * phi[i]
        v = P[j, j] * f
        a0 = alpha
        alpha = a0 + v * f
        lam = -f / a0
        P[j, j] = P[j, j] * (a0 / alpha)
        b[j] = v
        for i in range(j):
            t = P[i, j]
            P[i, j] = t + b[i] * lam
            b[i] = b[i] + t * v
    g = e_eff / alpha                  # K = b / alpha, alpha = m^2/h + phi^T P phi
    for i in range(n1):
        bt[i] += b[i] * g
    sig, sig_rho = _sigmas(theta, rho, mods)
    if sig > 0.0 or sig_rho > 0.0:     # leakage -h sigma P beta
        w = work[3 * n1:4 * n1]
        for i in range(nt):
            w[i] = sig * bt[i]
        w[nt] = sig_rho * bt[nt]
        _ud_times(P, w)
        for i in range(n1):
            bt[i] -= h * w[i]
    _project_rho_ud(P, bt, sgn, mods)
    rn = bt[nt]
    tmax = mods[M_THETA_MAX]
    if tmax > 0.0:                     # the ball ||theta|| <= theta_max, in the metric of beta_theta's covariance
        dth = bt[:nt]
        for i in range(nt):
            dth[i] = bt[i] / rn - theta[i]
        out = _outward(theta, dth, tmax)
        if out > 0.0:
            gt = work[3 * n1:4 * n1]
            for i in range(nt):
                gt[i] = theta[i]
            gt[nt] = 0.0
            _ud_times(P, gt)
            _remove_outward(theta, dth, gt[:nt], out)
        _add_on_ball(theta, dth, tmax)
    else:
        for i in range(nt):
            theta[i] = bt[i] / rn
    rho[0] = rn
    _covariance_ud(P, P0, phi, alpha - R, h, mods)


@kernel
def _ud_times(P, w):
    """``w <- U D U^T w`` in place, for the UD factors held in ``P``."""
    n1 = P.shape[0]
    for j in range(n1 - 1, -1, -1):    # w <- D U^T w, from the last entry (each reads the entries before it)
        acc = w[j]
        for i in range(j):
            acc += P[i, j] * w[i]
        w[j] = P[j, j] * acc
    for i in range(n1):                # w <- U w, from the first entry (each reads the entries after it)
        acc = w[i]
        for j in range(i + 1, n1):
            acc += P[i, j] * w[j]
        w[i] = acc


@kernel
def _project_rho_ud(P, bt, sgn, mods):
    """Project ``rho = bt[-1]`` onto ``rho_min <= sign[k_p] rho <= rho_max`` in ``P``'s metric.

    ``P e_rho = d_rho U[:, rho]`` and ``P_rho,rho = d_rho`` (``rho`` is the last parameter), so the
    projection ``beta <- beta - P e_rho (rho - rho_b) / P_rho,rho`` moves along ``U``'s last column.
    """
    n1 = P.shape[0]
    last = n1 - 1
    rmin = mods[M_RHO_MIN]
    rmax = mods[M_RHO_MAX]
    r = sgn * bt[last]
    target = 0.0
    if rmin > 0.0 and r < rmin:
        target = sgn * rmin
    elif rmax > 0.0 and r > rmax:
        target = sgn * rmax
    else:
        return
    d = bt[last] - target
    for i in range(last):
        bt[i] -= P[i, last] * d
    bt[last] = target


@kernel
def _covariance_ud(P, P0, phi, q0, h, mods):
    """Forgetting and resetting of the UD factors held in ``P``.

    Forgetting multiplies ``D`` by ``1 + h beta`` while ``trace P < M_PMAX``.  Resetting (to the factors
    of ``P(0)``) fires when the gain along the current regressor, ``phi^T P phi`` before the step
    (``q0``), has fallen below ``M_RESET`` times its value under ``P(0)``: directions the input never
    excites keep ``P(0)``, so a test on ``lambda_min(P)`` would never fire.  A ``D`` entry that is not
    positive and finite also resets.
    """
    n1 = P.shape[0]
    beta = mods[M_FORGET]
    if beta > 0.0:
        tr = 0.0
        for j in range(n1):
            col = 1.0
            for i in range(j):
                col += P[i, j] * P[i, j]
            tr += col * P[j, j]
        if tr < mods[M_PMAX]:
            for j in range(n1):
                P[j, j] *= 1.0 + h * beta
    reset = mods[M_RESET]
    fire = False
    if reset > 0.0:
        q00 = 0.0
        for j in range(n1):            # phi^T P(0) phi = sum_j d_j (U^T phi)_j^2 with P(0)'s factors
            f = phi[j]
            for i in range(j):
                f += P0[i, j] * phi[i]
            q00 += P0[j, j] * f * f
        fire = q0 < reset * q00
    for i in range(n1):
        if not (P[i, i] > 0.0 and P[i, i] < np.inf):
            fire = True
    if fire:
        _reset_ud(P, P0)


@kernel
def _reset_ud(P, P0):
    """``P <- P(0)``: its UD factors (a loop: a slice assignment needs numba's runtime for its overlap check)."""
    for i in range(P.shape[0]):
        for j in range(P.shape[1]):
            P[i, j] = P0[i, j]


@kernel
def _project_ball(theta, dth, Gam, tmax, gt):
    """Remove from ``dth`` its part leaving ``||theta|| <= tmax`` (gradient projection in the metric ``Gam``)."""
    nt = theta.shape[0]
    out = _outward(theta, dth, tmax)
    if out <= 0.0:
        return
    for i in range(nt):
        acc = 0.0
        for j in range(nt):
            acc += Gam[i, j] * theta[j]
        gt[i] = acc
    _remove_outward(theta, dth, gt, out)


@kernel
def _outward(theta, dth, tmax):
    """``theta^T dth`` when ``theta`` is on the ball ``||theta|| = tmax`` and ``dth`` points out of it, else 0."""
    if np.sqrt(np.dot(theta, theta)) < tmax * (1.0 - 1e-12):
        return 0.0
    out = np.dot(theta, dth)          # theta^T Gamma tau (dth = h Gamma tau)
    return out if out > 0.0 else 0.0


@kernel
def _remove_outward(theta, dth, gt, out):
    """``dth -= gt out / (theta^T gt)``, ``gt = G theta`` in the projection's metric ``G``."""
    nt = theta.shape[0]
    tgt = 0.0
    for i in range(nt):
        tgt += theta[i] * gt[i]       # theta^T G theta > 0
    for i in range(nt):
        dth[i] -= gt[i] * out / tgt


