"""Generative adaptive subspace self-organising map (GASSOM; Chandrapala & Shi 2014).

Paper Eqs. 2-4 and 11-12. Each of ``n_subspaces`` units on a 2-D map owns an orthonormal
``dim x 2`` basis. The response of a unit to a patch is its squared projection length; the
best-fitting unit gives the reconstruction error. Learning moves every basis towards the
patches it explains, weighted by ``h``: the posterior over units under a hidden Markov model
(emission = subspace likelihood, transition = the slowness prior on the map), forward-filtered
over frames separately for every patch position, then spread on the map by a shrinking
neighbourhood as in ASSOM.

Speed: projections for all units are one ``(n, dim) @ (dim, 2N)`` product; residual norms come
from ``|x|^2 - |c|^2`` and the update from two matrix products, so the ``n x N x dim`` residual
tensor is never built.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

__all__ = ["GassomConfig", "Encoding", "Gassom"]


@dataclass(frozen=True)
class GassomConfig:
    """Hyper-parameters (defaults: the authors' lab's public GASSOM code, SPEC 6).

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
    coefficients : (n, 2, N) projections ``Phi_n^T x`` (reused by the update).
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


def _orthonormalise_inplace(basis: np.ndarray, tmp: np.ndarray) -> None:
    """Gram-Schmidt on the two columns of every unit, vectorised, in place.

    ``basis`` is (d, 2, N) float32 (the internal layout), ``tmp`` a (d, N) float32 scratch.
    """
    b1, b2 = basis[:, 0], basis[:, 1]
    b1 *= 1.0 / np.sqrt(np.einsum("dn,dn->n", b1, b1))
    np.multiply(b1, np.einsum("dn,dn->n", b1, b2), out=tmp)
    b2 -= tmp
    b2 *= 1.0 / np.sqrt(np.einsum("dn,dn->n", b2, b2))


def _apply_map_kernel(p: np.ndarray, k_r: np.ndarray, k_c: np.ndarray) -> np.ndarray:
    """``p @ kron(k_r, k_c)`` for p (n, R*C) without forming the (RC, RC) kernel."""
    n = p.shape[0]
    rows, cols = k_r.shape[0], k_c.shape[0]
    # two plain 2-D GEMMs (batched small matmuls are slow in numpy)
    q = (p.reshape(n * rows, cols) @ k_c).reshape(n, rows, cols).transpose(0, 2, 1)
    q = q.reshape(n * cols, rows) @ k_r
    return q.reshape(n, cols, rows).transpose(0, 2, 1).reshape(n, rows * cols)


class Gassom:
    """A GASSOM over ``dim``-dimensional patches.

    Parameters
    ----------
    config : GassomConfig
    rng : np.random.Generator used for the random orthonormal initialisation.

    Attributes
    ----------
    bases_ : (N, dim, 2) float32 view, orthonormal columns per unit (stored as (dim, 2, N) so
        one matrix product projects onto all units).
    n_updates_ : number of :meth:`partial_fit` calls (drives the schedules).
    belief_ : (n_positions, N) float32 filtered posterior of the last frame, or None at the start
        of a sequence (see :meth:`reset_sequence`).
    """

    def __init__(self, config: GassomConfig | None = None, rng: np.random.Generator | None = None):
        self.config = config or GassomConfig()
        if rng is None:
            raise ValueError("expected an explicit np.random.Generator for the initial bases")
        c = self.config
        self._basis = rng.standard_normal((c.dim, 2, c.n_subspaces)).astype(np.float32)
        _orthonormalise_inplace(self._basis, np.empty((c.dim, c.n_subspaces), np.float32))
        self.n_updates_ = 0
        self.belief_: np.ndarray | None = None
        # Both map kernels are Gaussians of squared map distance, hence separable into a row and
        # a column factor: applying them costs two (18 x 18) products instead of one (324 x 324).
        rows, cols = c.map_shape
        self._sq_r = _axis_sq(rows)
        self._sq_c = _axis_sq(cols)
        g_r = _gauss(self._sq_r, c.transition_sigma)
        g_c = _gauss(self._sq_c, c.transition_sigma)
        self._trans_r = (g_r / g_r.sum(axis=1, keepdims=True)).astype(np.float32)
        self._trans_c = (g_c / g_c.sum(axis=1, keepdims=True)).astype(np.float32)
        # log emission = gain * Proj + const for unit-length inputs
        self._gain = np.float32(0.5 / c.sigma_n**2 - 0.5 / c.sigma_w**2)

    @property
    def bases_(self) -> np.ndarray:
        """(N, dim, 2) float32 view of the bases."""
        return self._basis.transpose(2, 0, 1)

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
        coef = (x @ self._basis.reshape(c.dim, 2 * c.n_subspaces)).reshape(n, 2, c.n_subspaces)
        c0, c1 = coef[:, 0], coef[:, 1]
        resp = c0 * c0 + c1 * c1
        best = np.argmax(resp, axis=1)
        sq_norms = np.einsum("nd,nd->n", x, x)
        errors = np.maximum(sq_norms - resp[np.arange(n), best], 0.0)
        return Encoding(resp, best, errors, coef, sq_norms)

    # --- learning --------------------------------------------------------------------------
    def learning_rate(self) -> float:
        """Current learning rate (schedule of SPEC 6, in updates)."""
        c = self.config
        return c.lr_start * float(np.exp(-self.n_updates_ / c.lr_tau)) + c.lr_end

    def neighbourhood_width(self) -> float:
        """Current neighbourhood width on the map (schedule of SPEC 6, in updates)."""
        c = self.config
        return c.nb_start * float(np.exp(-self.n_updates_ / c.nb_tau)) + c.nb_end

    def reset_sequence(self) -> None:
        """Forget the filtered posterior: the next frame starts a new sequence.

        Call it when the patch at a position no longer continues the previous one (saccade,
        new scene); the slowness prior only holds within a fixation.
        """
        self.belief_ = None

    def posterior(self, enc: Encoding, *, advance: bool = True) -> np.ndarray:
        """Filtered posterior over units per patch position, (n, N) float32.

        Emission ``exp(-Proj/(2 sw^2) - (1-Proj)/(2 sn^2))`` with Proj the fraction of the
        patch's energy inside the subspace, times the transition prior applied to the previous
        frame's belief at the same position (uniform at the start of a sequence).
        ``advance=False`` leaves the stored belief untouched.
        """
        sq = np.maximum(enc.sq_norms, 1e-12)[:, None]
        loglik = self._gain * (enc.responses / sq)
        loglik -= loglik.max(axis=1, keepdims=True)
        post = np.exp(loglik)
        prev = self.belief_
        if prev is not None:
            if prev.shape != post.shape:
                msg = (f"expected {prev.shape[0]} patch positions as in the previous frame, "
                       f"got {post.shape[0]}")
                raise ValueError(msg)
            c = self.config
            prior = _apply_map_kernel(prev, self._trans_r, self._trans_c)
            prior *= np.float32(1.0 - c.p_uniform)
            prior += np.float32(c.p_uniform / c.n_subspaces)  # belief rows sum to 1
            post *= prior
        post /= post.sum(axis=1, keepdims=True)
        if advance:
            self.belief_ = post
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
        n = x.shape[0]
        post = self.posterior(enc)
        width = self.neighbourhood_width()
        k_r = _gauss(self._sq_r, width).astype(np.float32)
        k_c = _gauss(self._sq_c, width).astype(np.float32)
        h = _apply_map_kernel(post, k_r, k_c)  # posterior spread on the map, winner weight ~1
        sq = enc.sq_norms[:, None]
        norms2 = np.maximum(sq - enc.responses, 0.0) * sq  # (|x~| |x|)^2
        w = np.where(norms2 > 1e-16, h / np.sqrt(np.maximum(norms2, 1e-16)), 0.0)
        coef = enc.coefficients
        wc = coef * w.astype(np.float32)[:, None, :]  # (n, 2, N)
        # sum_j w (x_j - Phi c_j) c_j^T  ==  sum_j w x_j c_j^T - Phi sum_j w c_j c_j^T, so
        # Phi + lr dPhi = lr sum_j w x_j c_j^T + Phi (I - lr M),  M = sum_j w c_j c_j^T
        lr = np.float32(self.learning_rate())
        mix = np.einsum("jan,jbn->abn", wc, coef)  # M, (2, 2, N)
        mix *= -lr
        mix[0, 0] += 1.0
        mix[1, 1] += 1.0
        new = (x.T @ wc.reshape(n, 2 * c.n_subspaces)).reshape(c.dim, 2, c.n_subspaces)
        new *= lr
        b = self._basis
        tmp = np.empty((c.dim, c.n_subspaces), np.float32)
        for j in (0, 1):
            for i in (0, 1):
                np.multiply(b[:, i], mix[i, j], out=tmp)
                new[:, j] += tmp
        _orthonormalise_inplace(new, tmp)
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
        self._basis = np.ascontiguousarray(bases.transpose(1, 2, 0))
        self.n_updates_ = int(state["n_updates"])
        belief = state.get("belief")
        self.belief_ = None if belief is None else np.asarray(belief, dtype=np.float32).copy()
        return self
