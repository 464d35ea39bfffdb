"""Generative adaptive subspace self-organising map (GASSOM; Chandrapala & Shi 2014).

Paper Eqs. 2-4 and 11-12. Each of ``n_subspaces`` units on a 2-D map owns an orthonormal
``dim x 2`` basis. The response of a unit to a patch is its squared projection length; the
best-fitting unit gives the reconstruction error. Learning moves every basis towards the
patches it explains, weighted by ``h``: the posterior over units under a hidden Markov model
(emission = subspace likelihood, transition = the slowness prior on the map), forward-filtered
over frames separately for every patch position, then spread on the map by a shrinking
neighbourhood as in ASSOM.

Speed: projections for all units are one ``(2N, dim) @ (dim, n)`` product; residual norms come
from ``|x|^2 - |c|^2`` and the update from two matrix products, so the ``n x N x dim`` residual
tensor is never built. What lies between the products (responses, best unit, posterior, update
weights, the 2x2 mixing and the orthonormalisation) is a handful of compiled loops (numba), one
pass over each array instead of one numpy call per operation; they release the GIL, so other
threads of a process run alongside.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from aec_nodes._compiled import jit as _jit

__all__ = ["GassomConfig", "Encoding", "Gassom"]


@dataclass(frozen=True)
class GassomConfig:
    """Hyper-parameters (defaults: the authors' lab's public GASSOM code; see docs/deviations.md).

    Attributes
    ----------
    n_subspaces, map_shape, dim : 324 units on an 18x18 map, 200-d binocular inputs.
    sigma_w, sigma_n : std of the signal inside / the noise outside a subspace (unit inputs).
    p_uniform : weight of the uniform part of the transition prior (rest: Gaussian on the map).
    transition_sigma : width of the Gaussian part, in map units.
    lr_start, lr_tau, lr_end : learning rate ``lr_start * exp(-t / lr_tau) + lr_end``.
    nb_start, nb_tau, nb_end : neighbourhood width ``nb_start * exp(-t / nb_tau) + nb_end``.
    """

    n_subspaces: int = 324
    map_shape: tuple[int, int] = (18, 18)
    dim: int = 200
    sigma_w: float = 2.0
    sigma_n: float = 0.2
    p_uniform: float = 0.5
    transition_sigma: float = 0.5
    lr_start: float = 8e-4
    lr_tau: float = 1e4
    lr_end: float = 1e-5
    nb_start: float = 2.0
    nb_tau: float = 1e4
    nb_end: float = 0.2

    def __post_init__(self) -> None:
        rows, cols = self.map_shape
        if rows * cols != self.n_subspaces:
            msg = f"expected map_shape to hold n_subspaces={self.n_subspaces} units, got {self.map_shape}"
            raise ValueError(msg)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not v >= 0:
                raise ValueError(f"The {f.name!r} parameter of GassomConfig must be >= 0. Got {v}.")
        if self.sigma_n <= 0 or self.sigma_w <= 0 or self.lr_tau <= 0 or self.nb_tau <= 0:
            raise ValueError("sigma_n, sigma_w, lr_tau and nb_tau must be > 0")
        if not 0.0 <= self.p_uniform <= 1.0:
            raise ValueError(f"expected p_uniform in [0, 1], got {self.p_uniform}")


class Encoding(NamedTuple):
    """One frame of patches encoded by a GASSOM.

    responses : (n, N) squared projection lengths (Eq. 2).
    best : (n,) index of the best-fitting unit (Eq. 12).
    errors : (n,) squared residual to the best unit (Eq. 11 before averaging).
    coefficients : (2, N, n) projections ``Phi_k^T x_j``, units-first (reused by the update).
    sq_norms : (n,) ``|x|^2``.
    """

    responses: np.ndarray
    best: np.ndarray
    errors: np.ndarray
    coefficients: np.ndarray
    sq_norms: np.ndarray


def _axis_sq(n: int) -> np.ndarray:
    """Squared distances between the n positions of one map axis, (n, n) float64."""
    idx = np.arange(n, dtype=np.float64)
    return (idx[:, None] - idx[None, :]) ** 2


def _gauss(sq: np.ndarray, sigma: float) -> np.ndarray:
    """``exp(-sq / (2 sigma^2))`` with values below 1e-20 set to 0.

    The tails would otherwise be float32 subnormals, which make the map products ~30x slower.
    """
    g = np.exp(-sq / (2.0 * sigma * sigma))
    return np.where(g > 1e-20, g, 0.0)


@lru_cache(maxsize=8)
def _neighbourhood(n: int, width: float) -> np.ndarray:
    """The update's neighbourhood factor of one map axis of ``n`` units, (n, n) float32,
    read-only.

    Cached: every scale's GASSOM updates once a frame at the same width (the same schedule
    and update count), and a square map's two factors are one, so a frame computes it once
    instead of twice per scale.
    """
    k = _gauss(_axis_sq(n), width).astype(np.float32)
    k.setflags(write=False)
    return k


# Compiled loops (aec_nodes._compiled): float32 arrays in, results written into given arrays.


@_jit
def _normalise_unit(basis, k, n11, n12, n22):  # noqa: ANN001, ANN202
    """Gram-Schmidt of unit ``k``'s two vectors in place, from their 2x2 Gram matrix."""
    # b2 - (b1.b2 / |b1|^2) b1 has squared norm |b2|^2 - (b1.b2)^2 / |b1|^2
    along = n12 / n11
    inv2 = 1.0 / np.sqrt(n22 - n12 * along)
    inv1 = 1.0 / np.sqrt(n11)
    shift = along * inv2
    for i in range(basis.shape[2]):
        v0 = basis[0, k, i]
        basis[1, k, i] = basis[1, k, i] * inv2 - v0 * shift
        basis[0, k, i] = v0 * inv1


@_jit
def _orthonormalise(basis):  # noqa: ANN001, ANN202
    """Orthonormalise the two vectors of every unit of ``basis`` (2, N, d) in place."""
    for k in range(basis.shape[1]):
        n11 = n12 = n22 = 0.0
        for i in range(basis.shape[2]):
            v0, v1 = basis[0, k, i], basis[1, k, i]
            n11 += v0 * v0
            n12 += v0 * v1
            n22 += v1 * v1
        _normalise_unit(basis, k, n11, n12, n22)


@_jit
def _code(coef, x, resp, best, errors, sq_norms):  # noqa: ANN001, ANN202
    """Responses (N, n), best unit, squared residual to it and ``|x|^2`` from the projections."""
    n_units, n = resp.shape
    for j in range(n):
        total = 0.0
        for i in range(x.shape[1]):
            total += x[j, i] * x[j, i]
        sq_norms[j] = total
        best[j] = 0
        errors[j] = -1.0  # running top response until the last line
    for k in range(n_units):
        for j in range(n):
            r = coef[0, k, j] * coef[0, k, j] + coef[1, k, j] * coef[1, k, j]
            resp[k, j] = r
            if r > errors[j]:  # strict: the first maximum wins, as np.argmax
                errors[j] = r
                best[j] = k
    for j in range(n):
        errors[j] = max(sq_norms[j] - errors[j], 0.0)


@_jit
def _filter(post, prior, prior_weight, prior_floor):  # noqa: ANN001, ANN202
    """Emissions ``post`` (N, n) times ``prior * weight + floor``, columns normalised to 1."""
    n_units, n = post.shape
    total = np.zeros(n, np.float32)
    for k in range(n_units):
        for j in range(n):
            p = post[k, j] * (prior[k, j] * prior_weight + prior_floor)
            post[k, j] = p
            total[j] += p
    for j in range(n):
        total[j] = 1.0 / total[j]
    for k in range(n_units):
        for j in range(n):
            post[k, j] *= total[j]


@_jit
def _update_weights(h, coef, resp, sq_norms, lr, weighted, mix):  # noqa: ANN001, ANN202
    """``weighted = coef * lr h / (|x~| |x|)`` (0 where the residual vanishes), (2, N, n), and
    ``mix = sum_j weighted_a coef_b`` as its three distinct entries (3, N)."""
    n_units, n = h.shape
    for k in range(n_units):
        m00 = m01 = m11 = 0.0
        for j in range(n):
            norms2 = (sq_norms[j] - resp[k, j]) * sq_norms[j]  # |x~|^2 |x|^2
            w = lr * h[k, j] / np.sqrt(norms2) if norms2 > 1e-16 else 0.0
            c0, c1 = coef[0, k, j], coef[1, k, j]
            a0, a1 = c0 * w, c1 * w
            weighted[0, k, j] = a0
            weighted[1, k, j] = a1
            m00 += a0 * c0
            m01 += a0 * c1
            m11 += a1 * c1
        mix[0, k], mix[1, k], mix[2, k] = m00, m01, m11


@_jit
def _mix_and_orthonormalise(new, basis, mix):  # noqa: ANN001, ANN202
    """``new += basis (I - mix)`` per unit, then orthonormalise ``new`` in place."""
    for k in range(new.shape[1]):
        m00, m01, m11 = 1.0 - mix[0, k], -mix[1, k], 1.0 - mix[2, k]
        n11 = n12 = n22 = 0.0
        for i in range(new.shape[2]):
            p0, p1 = basis[0, k, i], basis[1, k, i]
            v0 = new[0, k, i] + p0 * m00 + p1 * m01
            v1 = new[1, k, i] + p0 * m01 + p1 * m11
            new[0, k, i] = v0
            new[1, k, i] = v1
            n11 += v0 * v0
            n12 += v0 * v1
            n22 += v1 * v1
        _normalise_unit(new, k, n11, n12, n22)


def _apply_map_kernel(p: np.ndarray, k_r: np.ndarray, k_c: np.ndarray) -> np.ndarray:
    """``kron(k_r, k_c).T @ p`` for p (R*C, n) without forming the (RC, RC) kernel.

    Units-first layout: the row factor is one GEMM over the leading axis, the column factor
    R small GEMMs, and no array is transposed.
    """
    rows, cols = k_r.shape[0], k_c.shape[0]
    n = p.shape[1]
    q = (k_r.T @ p.reshape(rows, cols * n)).reshape(rows, cols, n)
    return np.matmul(k_c.T, q).reshape(rows * cols, n)


class Gassom:
    """A GASSOM over ``dim``-dimensional patches.

    Parameters
    ----------
    config : GassomConfig
    rng : np.random.Generator used for the random orthonormal initialisation.

    Attributes
    ----------
    bases_ : (N, dim, 2) float32 view, orthonormal columns per unit (stored as (2, N, dim), so
        one matrix product projects onto all units and every vector is contiguous).
    n_updates_ : number of :meth:`partial_fit` calls (drives the schedules).
    belief_ : (n_positions, N) float32 filtered posterior of the last frame, or None at the start
        of a sequence (see :meth:`reset_sequence`).

    Internally every per-patch quantity is held units-first, (N, n): the map kernels then act
    on the leading axis and the update's products need no transposed copies.
    """

    def __init__(self, config: GassomConfig | None = None, rng: np.random.Generator | None = None):
        self.config = config or GassomConfig()
        if rng is None:
            raise ValueError("expected an explicit np.random.Generator for the initial bases")
        c = self.config
        init = rng.standard_normal((c.dim, 2, c.n_subspaces)).astype(np.float32)
        self._basis = np.ascontiguousarray(init.transpose(1, 2, 0))
        _orthonormalise(self._basis)
        self.n_updates_ = 0
        self._belief: np.ndarray | None = None  # (N, n)
        # Both map kernels are Gaussians of squared map distance, hence separable into a row and
        # a column factor: applying them costs two (18 x 18) products instead of one (324 x 324).
        rows, cols = c.map_shape
        g_r = _gauss(_axis_sq(rows), c.transition_sigma)
        g_c = _gauss(_axis_sq(cols), c.transition_sigma)
        self._trans_r = (g_r / g_r.sum(axis=1, keepdims=True)).astype(np.float32)
        self._trans_c = (g_c / g_c.sum(axis=1, keepdims=True)).astype(np.float32)
        # log emission = gain * Proj + const for unit-length inputs
        self._gain = np.float32(0.5 / c.sigma_n**2 - 0.5 / c.sigma_w**2)

    @property
    def bases_(self) -> np.ndarray:
        """(N, dim, 2) float32 view of the bases."""
        return self._basis.transpose(1, 2, 0)

    @property
    def belief_(self) -> np.ndarray | None:
        """(n_positions, N) filtered posterior of the last frame (a view), or None."""
        return None if self._belief is None else self._belief.T

    # --- inference -----------------------------------------------------------------------
    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.config.dim:
            raise ValueError(f"expected patches of shape (n, {self.config.dim}), got {x.shape}")
        return x

    def responses(self, x: np.ndarray) -> np.ndarray:
        """Squared projection lengths (Eq. 2). (n, dim) -> (n, N) float32."""
        return self.encode(x).responses

    def encode(self, x: np.ndarray) -> Encoding:
        """Responses, best unit and reconstruction error per patch (Eqs. 2, 11, 12)."""
        x = self._check(x)
        n = x.shape[0]
        c = self.config
        coef = (self._basis.reshape(2 * c.n_subspaces, c.dim) @ x.T).reshape(2, c.n_subspaces, n)
        resp = np.empty((c.n_subspaces, n), np.float32)
        best = np.empty(n, np.intp)
        errors = np.empty(n, np.float32)
        sq_norms = np.empty(n, np.float32)
        _code(coef, x, resp, best, errors, sq_norms)
        return Encoding(resp.T, best, errors, coef, sq_norms)

    # --- learning --------------------------------------------------------------------------
    def learning_rate(self) -> float:
        """Current learning rate: ``lr_start exp(-t / lr_tau) + lr_end``, t in updates."""
        c = self.config
        return c.lr_start * float(np.exp(-self.n_updates_ / c.lr_tau)) + c.lr_end

    def neighbourhood_width(self) -> float:
        """Current neighbourhood width: ``nb_start exp(-t / nb_tau) + nb_end``, t in updates."""
        c = self.config
        return c.nb_start * float(np.exp(-self.n_updates_ / c.nb_tau)) + c.nb_end

    def reset_sequence(self) -> None:
        """Forget the filtered posterior: the next frame starts a new sequence.

        Call it when the patch at a position no longer continues the previous one (saccade,
        new scene); the slowness prior only holds within a fixation.
        """
        self._belief = None

    def posterior(self, enc: Encoding, *, advance: bool = True) -> np.ndarray:
        """Filtered posterior over units per patch position, (n, N) float32.

        Emission ``exp(-Proj/(2 sw^2) - (1-Proj)/(2 sn^2))`` with Proj the fraction of the
        patch's energy inside the subspace, times the transition prior applied to the previous
        frame's belief at the same position (uniform at the start of a sequence).
        ``advance=False`` leaves the stored belief untouched.
        """
        return self._posterior(enc, advance).T

    def _posterior(self, enc: Encoding, advance: bool) -> np.ndarray:
        """:meth:`posterior`, units-first (N, n)."""
        # log emission up to a constant: gain * Proj / |x|^2 lies in [0, gain] (gain ~12), so
        # its exp needs no max-subtraction in float32
        post = enc.responses.T * (self._gain / np.maximum(enc.sq_norms, 1e-12))
        np.exp(post, out=post)  # numpy's exp is vectorised, the compiled loop's is not
        prev = self._belief
        if prev is None:
            post /= post.sum(axis=0)
        else:
            if prev.shape != post.shape:
                msg = (f"expected {prev.shape[1]} patch positions as in the previous frame, "
                       f"got {post.shape[1]}")
                raise ValueError(msg)
            c = self.config
            prior = _apply_map_kernel(prev, self._trans_r, self._trans_c)
            # belief columns sum to 1, so the mixed prior does too
            _filter(post, prior, np.float32(1.0 - c.p_uniform),
                    np.float32(c.p_uniform / c.n_subspaces))
        if advance:
            self._belief = post
        return post

    def partial_fit(self, x: np.ndarray, encoding: Encoding | None = None) -> Gassom:
        """One online update (Eqs. 3-4) from one frame of patches; returns self.

        Parameters
        ----------
        x : (n, dim) patches of this frame, one per position (positions fixed across frames).
        encoding : :meth:`encode` of ``x`` under the current bases, to avoid recomputing it.
        """
        x = self._check(x)
        enc = self.encode(x) if encoding is None else encoding
        c = self.config
        post = self._posterior(enc, advance=True)
        width = self.neighbourhood_width()
        rows, cols = c.map_shape
        h = _apply_map_kernel(post, _neighbourhood(rows, width), _neighbourhood(cols, width))  # posterior spread on the map, winner weight ~1
        # sum_j w (x_j - Phi c_j) c_j^T  ==  sum_j w x_j c_j^T - Phi sum_j w c_j c_j^T, so
        # Phi + lr dPhi = lr sum_j w x_j c_j^T + Phi (I - lr M),  M = sum_j w c_j c_j^T,
        # with w = h / (|x~| |x|), |x~|^2 = |x|^2 - Proj
        weighted = np.empty_like(enc.coefficients)
        mix = np.empty((3, c.n_subspaces), np.float32)  # lr M: entries 00, 01 (= 10), 11
        _update_weights(h, enc.coefficients, enc.responses.T, enc.sq_norms,
                        np.float32(self.learning_rate()), weighted, mix)
        new = (weighted.reshape(2 * c.n_subspaces, -1) @ x).reshape(2, c.n_subspaces, c.dim)
        _mix_and_orthonormalise(new, self._basis, mix)
        self._basis = new
        self.n_updates_ += 1
        return self

    # --- state -----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """Every learned quantity as arrays (bases, counter, filter belief)."""
        state = {"bases": self.bases_.copy(), "n_updates": np.int64(self.n_updates_)}
        if self.belief_ is not None:
            state["belief"] = self.belief_.copy()
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> Gassom:
        """Restore :meth:`state_dict` output; shapes must match this config."""
        bases = np.asarray(state["bases"], dtype=np.float32)
        c = self.config
        expected = (c.n_subspaces, c.dim, 2)
        if bases.shape != expected:
            raise ValueError(f"expected bases of shape {expected}, got {bases.shape}")
        self._basis = np.ascontiguousarray(bases.transpose(2, 0, 1))
        self.n_updates_ = int(state["n_updates"])
        belief = state.get("belief")
        self._belief = None if belief is None else np.ascontiguousarray(
            np.asarray(belief, dtype=np.float32).T)
        return self
