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


def _orthonormalise_inplace(basis: np.ndarray) -> None:
    """Gram-Schmidt on the two vectors of every unit, vectorised, in place.

    ``basis`` is (2, N, d) float32, the internal layout (each vector contiguous). The
    coefficients come from the 2x2 Gram matrix of every unit, so the vectors are read for it
    once and rewritten once.
    """
    b1, b2 = basis
    gram = np.einsum("akd,bkd->abk", basis, basis)
    n11, n12, n22 = gram[0, 0], gram[0, 1], gram[1, 1]
    # b2 - (b1.b2 / |b1|^2) b1 has squared norm |b2|^2 - (b1.b2)^2 / |b1|^2
    along = n12 / n11
    inv2 = 1.0 / np.sqrt(n22 - n12 * along)
    b2 *= inv2[:, None]
    b2 -= b1 * (along * inv2)[:, None]
    b1 *= (1.0 / np.sqrt(n11))[:, None]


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
        _orthonormalise_inplace(self._basis)
        self.n_updates_ = 0
        self._belief: np.ndarray | None = None  # (N, n)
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
        resp = np.einsum("akj,akj->kj", coef, coef)  # (N, n)
        best = np.argmax(resp, axis=0)
        sq_norms = np.einsum("jd,jd->j", x, x)
        errors = np.maximum(sq_norms - resp[best, np.arange(n)], 0.0)
        return Encoding(resp.T, best, errors, coef, sq_norms)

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
        np.exp(post, out=post)
        prev = self._belief
        if prev is not None:
            if prev.shape != post.shape:
                msg = (f"expected {prev.shape[1]} patch positions as in the previous frame, "
                       f"got {post.shape[1]}")
                raise ValueError(msg)
            c = self.config
            prior = _apply_map_kernel(prev, self._trans_r, self._trans_c)
            prior *= np.float32(1.0 - c.p_uniform)
            prior += np.float32(c.p_uniform / c.n_subspaces)  # belief columns sum to 1
            post *= prior
        post /= post.sum(axis=0)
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
        k_r = _gauss(self._sq_r, width).astype(np.float32)
        k_c = _gauss(self._sq_c, width).astype(np.float32)
        h = _apply_map_kernel(post, k_r, k_c)  # posterior spread on the map, winner weight ~1
        # lr w = lr h / (|x~| |x|), |x~|^2 = |x|^2 - Proj; 0 where the residual vanishes
        norms2 = enc.sq_norms - enc.responses.T
        norms2 *= enc.sq_norms
        degenerate = norms2 <= 1e-16
        np.maximum(norms2, 1e-16, out=norms2)
        np.sqrt(norms2, out=norms2)
        norms2 *= np.float32(1.0 / self.learning_rate())
        lr_w = np.divide(h, norms2, out=h)
        lr_w[degenerate] = 0.0
        coef = enc.coefficients  # (2, N, n)
        wc = coef * lr_w
        # sum_j w (x_j - Phi c_j) c_j^T  ==  sum_j w x_j c_j^T - Phi sum_j w c_j c_j^T, so
        # Phi + lr dPhi = lr sum_j w x_j c_j^T + Phi (I - lr M),  M = sum_j w c_j c_j^T
        mix = np.einsum("akj,bkj->abk", wc, coef)  # lr M, (2, 2, N)
        np.negative(mix, out=mix)
        mix[0, 0] += 1.0
        mix[1, 1] += 1.0
        new = (wc.reshape(2 * c.n_subspaces, -1) @ x).reshape(2, c.n_subspaces, c.dim)
        new += np.einsum("akd,abk->bkd", self._basis, mix)
        _orthonormalise_inplace(new)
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
