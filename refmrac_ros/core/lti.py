"""Linear time-invariant models, polynomials and exact discretisation.

Polynomials are 1-D float arrays of coefficients, highest power first (the
``numpy.polyval`` convention).  State-space models are single-input
single-output: ``dx/dt = A x + b u``, ``y = c x`` (paper eqs. (1.1), (1.2)).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError

#: Relative tolerance under which a Markov parameter ``c A^i b`` counts as zero.
MARKOV_RTOL = 1e-9


def as_poly(p, name: str = "polynomial") -> np.ndarray:
    """Return ``p`` as a float coefficient array with leading zeros removed."""
    arr = np.atleast_1d(np.asarray(p, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise DimensionError(name, "must be a non-empty list of coefficients")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, "coefficients must be finite")
    nz = np.flatnonzero(arr)
    return arr[nz[0]:] if nz.size else np.zeros(1)


def poly_from_roots(roots) -> np.ndarray:
    """Monic real polynomial with the given roots (complex ones in pairs)."""
    r = np.asarray(roots, dtype=complex)
    if r.ndim != 1 or r.size == 0:
        return np.real(np.poly(r))
    return _poly_of(r.tobytes()).copy()


@functools.lru_cache(maxsize=256)       # a sweep builds the same filters' polynomials thousands of times
def _poly_of(data: bytes) -> np.ndarray:
    return np.real(np.poly(np.frombuffer(data, dtype=complex)))


def is_hurwitz_poly(p) -> bool:
    """True when every root of ``p`` has a negative real part."""
    p = as_poly(p)
    return p.size == 1 or bool(np.all(np.roots(p).real < 0))


def poly_add(*ps: np.ndarray) -> np.ndarray:
    """Sum of polynomials of any degrees."""
    n = max(len(p) for p in ps)
    out = np.zeros(n)
    for p in ps:
        out[n - len(p):] += p
    return out


def poly_of_matrix(p: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Evaluate the polynomial ``p`` at the square matrix ``A`` (Horner)."""
    out = np.zeros_like(A)
    eye = np.eye(A.shape[0])
    for coef in p:
        out = out @ A + coef * eye
    return out


def a_vector_poly(degree: int) -> list[np.ndarray]:
    """The paper's ``a(s) = [1, s, ..., s^(degree)]`` as a list of polynomials."""
    return [np.r_[1.0, np.zeros(i)] for i in range(degree + 1)]


@dataclass(frozen=True)
class TransferFunction:
    """``G(s) = k_p Z(s) / P(s)`` with monic ``Z`` and ``P`` (Section 2).

    Attributes
    ----------
    k_p : float
        High-frequency gain, ``c A^(n*-1) b``.
    Z : ndarray, shape (n - n* + 1,)
        Monic zero polynomial.
    P : ndarray, shape (n + 1,)
        Monic pole polynomial, ``det(sI - A)``.
    """

    k_p: float
    Z: np.ndarray
    P: np.ndarray

    @property
    def n(self) -> int:
        """Order (degree of ``P``)."""
        return len(self.P) - 1

    @property
    def relative_degree(self) -> int:
        """``n* = deg P - deg Z``."""
        return len(self.P) - len(self.Z)

    @property
    def zeros(self) -> np.ndarray:
        """Zeros of ``G(s)``, shape (n - n*,)."""
        return np.roots(self.Z) if len(self.Z) > 1 else np.zeros(0)

    @property
    def poles(self) -> np.ndarray:
        """Poles of ``G(s)``, shape (n,)."""
        return np.roots(self.P)

    def numerator(self) -> np.ndarray:
        """Numerator coefficients ``k_p Z(s)``, highest power first."""
        return self.k_p * self.Z

    def __call__(self, s: complex) -> complex:
        """``G(s)`` at the complex frequency ``s``."""
        return complex(self.k_p * np.polyval(self.Z, s) / np.polyval(self.P, s))


def transfer_function_of(num, den, name: str = "model") -> TransferFunction:
    """``G(s) = num(s)/den(s)`` (coefficients, highest power first) as a strictly proper :class:`TransferFunction`."""
    num = as_poly(num, f"{name}.num")
    den = as_poly(den, f"{name}.den")
    if not np.any(num):
        raise ConfigError(f"{name}.num", "must not be zero (the model would have no input)")
    if len(den) < 2:
        raise DimensionError(f"{name}.den", "must have degree 1 or more")
    if len(num) >= len(den):
        raise DimensionError(f"{name}.num", f"must have a degree below the denominator's {len(den) - 1} "
                                            f"(a strictly proper model), got {len(num) - 1}")
    return TransferFunction(float(num[0] / den[0]), num / num[0], den / den[0])


@dataclass(frozen=True)
class StateSpace:
    """Single-input single-output LTI model ``(A, b, c)``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    b : ndarray, shape (n,)
    c : ndarray, shape (n,)
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @classmethod
    def from_arrays(cls, A, b, c, name: str = "model") -> StateSpace:
        """Validate shapes and finiteness and build a model."""
        A = np.asarray(A, dtype=float)
        b = np.asarray(b, dtype=float).reshape(-1)
        c = np.asarray(c, dtype=float).reshape(-1)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise DimensionError(f"{name}.A", f"must be a square n x n matrix, got shape {A.shape}")
        n = A.shape[0]
        if b.shape != (n,):
            raise DimensionError(f"{name}.b", f"must have {n} entries to match A, got {b.size}")
        if c.shape != (n,):
            raise DimensionError(f"{name}.c", f"must have {n} entries to match A, got {c.size}")
        for key, arr in (("A", A), ("b", b), ("c", c)):
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"{name}.{key}", "entries must be finite numbers")
        A.setflags(write=False)
        b.setflags(write=False)
        c.setflags(write=False)
        return cls(A, b, c)

    @property
    def n(self) -> int:
        """Order ``n`` (states)."""
        return self.A.shape[0]

    def markov(self, i: int) -> float:
        """Markov parameter ``c A^i b``."""
        return float(self.c @ np.linalg.matrix_power(self.A, i) @ self.b)

    @property
    def relative_degree(self) -> int:
        """Smallest ``n*`` with ``c A^(n*-1) b != 0``; raises if ``G(s) = 0``."""
        scale = np.linalg.norm(self.c) * np.linalg.norm(self.b)
        anorm = max(float(np.linalg.norm(self.A, 2)), 1e-300)
        Ab = self.b.copy()
        for i in range(self.n):
            if abs(self.c @ Ab) > MARKOV_RTOL * scale * anorm**i:
                return i + 1
            Ab = self.A @ Ab
        raise AssumptionError("model", "transfer function c (sI - A)^-1 b is identically zero")

    def transfer_function(self) -> TransferFunction:
        """``G(s) = c (sI - A)^-1 b = k_p Z(s)/P(s)``.

        The numerator is ``c adj(sI - A) b`` from the Faddeev-LeVerrier
        recursion with the characteristic polynomial of ``A``.
        """
        n = self.n
        P = np.real(np.poly(self.A))
        num = self.c @ adjugate_coeffs(self.A, P) @ self.b  # powers s^0 .. s^(n-1)
        nstar = self.relative_degree
        k_p = self.markov(nstar - 1)
        deg_z = n - nstar
        Z = num[: deg_z + 1][::-1] / k_p
        Z[0] = 1.0  # exactly monic; the leading coefficient is k_p / k_p
        return TransferFunction(float(k_p), Z, P)

    def controllability(self) -> np.ndarray:
        """Controllability matrix ``[b, A b, ..., A^(n-1) b]``, shape (n, n)."""
        return np.column_stack([np.linalg.matrix_power(self.A, i) @ self.b for i in range(self.n)])

    def observability(self) -> np.ndarray:
        """Observability matrix ``[c; c A; ...; c A^(n-1)]``, shape (n, n)."""
        return np.vstack([self.c @ np.linalg.matrix_power(self.A, i) for i in range(self.n)])

    def is_controllable(self) -> bool:
        """True when ``(A, b)`` is controllable."""
        return _full_rank(self.controllability())

    def is_observable(self) -> bool:
        """True when ``(A, c)`` is observable."""
        return _full_rank(self.observability())

    def is_detectable(self) -> bool:
        """True when every mode of ``A`` that ``c`` does not see is stable (the PBH test on the modes with
        ``Re(lambda) >= 0``): a hidden stable mode leaves ``c (sI - A)^-1 b`` a model of lower order.
        """
        for lam in np.linalg.eigvals(self.A):
            if lam.real >= 0 and not _full_rank(np.vstack([lam * np.eye(self.n) - self.A, self.c[None, :]])):
                return False
        return True

    def discretize(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation: ``x+ = Phi x + Gamma u``."""
        return zoh(self.A, self.b.reshape(-1, 1), h)


def _full_rank(M: np.ndarray) -> bool:
    s = np.linalg.svd(M, compute_uv=False)
    return bool(s[-1] > 1e-10 * s[0]) if s.size and s[0] > 0 else False


def adjugate_coeffs(A: np.ndarray, charpoly: np.ndarray) -> np.ndarray:
    """Coefficient matrices of ``adj(sI - A) = sum_k B_k s^k``.

    Parameters
    ----------
    A : ndarray, shape (d, d)
    charpoly : ndarray, shape (d + 1,)
        Monic characteristic polynomial of ``A`` (highest power first).

    Returns
    -------
    ndarray, shape (d, d, d)
        ``B[k]`` is the coefficient of ``s^k``.
    """
    d = A.shape[0]
    B = np.zeros((d, d, d))
    B[d - 1] = np.eye(d)
    for k in range(d - 1, 0, -1):
        # B_{k-1} = A B_k + lambda_k I, lambda_k the coefficient of s^k.
        B[k - 1] = A @ B[k] + charpoly[d - k] * np.eye(d)
    return B


def companion(den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Controllable canonical realisation of ``1 / den(s)``.

    Returns ``(F, g)`` with state ``z = [v, v', ..., v^(d-1)]`` of
    ``v = 1/den(s) [q]``, so that ``num(s)/den(s) [q] = num_coeffs_low @ z``
    for any ``num`` of degree < d.
    """
    den = np.asarray(den, dtype=float)
    d = len(den) - 1
    F = np.zeros((d, d))
    F[:-1, 1:] = np.eye(d - 1)
    F[-1, :] = -den[::-1][:-1] / den[0]
    g = np.zeros(d)
    g[-1] = 1.0 / den[0]
    return F, g


def output_row(num: np.ndarray, d: int) -> np.ndarray:
    """Row ``C`` such that ``num(s)/den(s)[q] = C z`` for :func:`companion` state."""
    num = as_poly(num)
    if len(num) > d:
        raise DimensionError("filter", "numerator degree must be below the denominator degree")
    row = np.zeros(d)
    row[: len(num)] = num[::-1]
    return row


def _value_key(v):
    """A hashable key of an argument by value: arrays and models by their bytes."""
    if isinstance(v, np.ndarray):
        return ("a", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, StateSpace):
        return ("ss", _value_key(v.A), _value_key(v.b), _value_key(v.c))
    if isinstance(v, (list, tuple)):
        return ("l", tuple(_value_key(x) for x in v))
    return v


def memo_by_value(maxsize: int = 64):
    """Remember a pure function's results by the values of its arguments (arrays by their bytes).

    For the design computations that a sweep repeats with the same models
    thousands of times; the result is shared, so it must never be changed
    in place by a caller. Errors are not remembered.
    """
    def wrap(fn):
        cache: dict = {}

        @functools.wraps(fn)
        def inner(*args, **kw):
            key = (tuple(_value_key(a) for a in args), tuple(sorted((k, _value_key(v)) for k, v in kw.items())))
            try:
                return cache[key]
            except KeyError:
                pass
            out = fn(*args, **kw)
            if len(cache) >= maxsize:
                cache.pop(next(iter(cache)))
            cache[key] = out
            return out
        inner.cache = cache  # type: ignore[attr-defined]
        return inner
    return wrap


@functools.lru_cache(maxsize=512)
def _expm_of(data: bytes, size: int) -> np.ndarray:
    E = scipy.linalg.expm(np.frombuffer(data, dtype=float).reshape(size, size))
    E.flags.writeable = False
    return E


def expm(M: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(M)``, remembered for the last 512 matrices.

    A sweep builds thousands of controllers whose filters (and often plants)
    are the same: their exponentials are then computed once per process.
    """
    M = np.ascontiguousarray(M, dtype=float)
    return _expm_of(M.tobytes(), M.shape[0]).copy()


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation under a zero-order hold of the input over ``h``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


#: The hold on the follower's input over each period: ``zoh`` (held) or ``ramp`` (``u_k + delta_k (t - t_k) / h``).
U_HOLDS = ("zoh", "ramp")


def ramp(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation under a ramp ``u(t) = u_k + delta_k (t - t_k) / h`` on ``[t_k, t_k + h)``.

    ``x_{k+1} = Phi x_k + G u_k + G1 delta_k``: ``G`` is the response to a unit input held over the
    period, ``G1`` to one rising from 0 to 1 over it (the sampled design's ramp hold, docs/sampled_design.md).
    """
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)
    E = expm(M)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:]


def foh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation under a first-order (triangle) hold.

    The input is taken linear between samples, so
    ``x_k = Phi x_{k-1} + G0 u_{k-1} + G1 u_k`` (causal at sample k, since
    u_k is the sample just received).
    """
    Phi, Ga, Gb = ramp(A, B, h)
    return Phi, Ga - Gb, Gb
