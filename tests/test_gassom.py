"""GASSOM: Eq. 2 responses, Eqs. 11-12, learning lowers reconstruction error, orthonormality."""

import numpy as np
import pytest

from aec_nodes.rigs import pink_texture
from aec_nodes.gassom import Gassom, GassomConfig
from aec_nodes.patches import image_patches, normalise_patches

SMALL = GassomConfig(n_subspaces=36, map_shape=(6, 6))


def _unit(rng, n=50, d=200):
    x = rng.standard_normal((n, d)).astype(np.float32)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_responses_are_squared_projections_and_errors_residuals():
    rng = np.random.default_rng(0)
    g = Gassom(SMALL, np.random.default_rng(1))
    x = _unit(rng)
    enc = g.encode(x)
    b = g.bases_.astype(np.float64)
    for n in (0, 7, 35):
        proj = x.astype(np.float64) @ b[n]
        np.testing.assert_allclose(enc.responses[:, n], (proj**2).sum(axis=1), rtol=1e-4, atol=1e-6)
    resid = [np.linalg.norm(xi - b[m] @ (b[m].T @ xi)) ** 2 for xi, m in zip(x.astype(np.float64), enc.best)]
    np.testing.assert_allclose(enc.errors, resid, rtol=1e-3, atol=1e-5)
    np.testing.assert_array_equal(enc.best, np.argmax(enc.responses, axis=1))
    np.testing.assert_allclose(g.responses(x), enc.responses)


def _stream(n_frames, seed=0):
    """A fixed stereo stream: 1/f planes at small disparities, 10-frame fixations."""
    rng = np.random.default_rng(seed)
    textures = [pink_texture((128, 128), rng) for _ in range(3)]
    for k in range(n_frames):
        if k % 10 == 0:
            t = textures[rng.integers(3)]
            y, x, d = rng.integers(0, 60), rng.integers(5, 60), int(rng.integers(-2, 3))
        pl = image_patches(t[y : y + 55, x : x + 55], 5).reshape(100, 100)
        pr = image_patches(t[y : y + 55, x + d : x + d + 55], 5).reshape(100, 100)
        yield k % 10 == 0, normalise_patches(pl, pr)


def test_reconstruction_error_falls_and_bases_stay_orthonormal():
    g = Gassom(SMALL, np.random.default_rng(2))
    errors = []
    for start, x in _stream(400):
        if start:
            g.reset_sequence()
        enc = g.encode(x)
        errors.append(enc.errors.mean())
        g.partial_fit(x, enc)
    assert g.n_updates_ == 400
    assert np.mean(errors[-50:]) < 0.9 * np.mean(errors[:50])
    gram = np.einsum("ndi,ndj->nij", g.bases_, g.bases_)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(2), gram.shape), atol=1e-5)


def test_update_follows_eqs_3_4_term_by_term():
    """One update against a float64 loop over units and patches written from the equations:
    dPhi_k = lr sum_j h_kj (x_j - Phi_k Phi_k^T x_j) x_j^T Phi_k / (|x~_kj| |x_j|), then
    Gram-Schmidt; h = the posterior spread by a Gaussian of map distance (neighbourhood width)."""
    rng = np.random.default_rng(7)
    g = Gassom(SMALL, np.random.default_rng(8))
    for _, x in _stream(3, seed=1):  # a belief to carry over: the prior path is exercised
        g.partial_fit(x)
    x = next(_stream(1, seed=2))[1]
    x[3] = 0.0  # a flat patch contributes nothing
    x[4] = _unit(rng, 1)[0] * np.sqrt(2)
    post = g.posterior(g.encode(x), advance=False).astype(np.float64)
    lr, width = g.learning_rate(), g.neighbourhood_width()
    rows, cols = SMALL.map_shape
    pos = np.array([(k // cols, k % cols) for k in range(SMALL.n_subspaces)], np.float64)
    neighbourhood = np.exp(-((pos[:, None] - pos[None]) ** 2).sum(-1) / (2 * width**2))
    h = post @ neighbourhood  # (patches, units)
    expected = []
    for k, phi in enumerate(g.bases_.astype(np.float64)):
        step = np.zeros_like(phi)
        for j, xj in enumerate(x.astype(np.float64)):
            c = phi.T @ xj
            resid = xj - phi @ c
            scale = np.linalg.norm(resid) * np.linalg.norm(xj)
            if scale > 1e-8:
                step += h[j, k] * np.outer(resid, c) / scale
        b1, b2 = (phi + lr * step).T
        b1 = b1 / np.linalg.norm(b1)
        b2 = b2 - (b1 @ b2) * b1
        expected.append(np.stack([b1, b2 / np.linalg.norm(b2)], axis=1))
    before = g.bases_.astype(np.float64)
    g.partial_fit(x)
    change, expected_change = g.bases_ - before, np.array(expected) - before
    np.testing.assert_allclose(change, expected_change, atol=5e-3 * np.abs(expected_change).max())


def test_posterior_is_a_distribution_and_slowness_prior_carries_over():
    rng = np.random.default_rng(3)
    g = Gassom(SMALL, np.random.default_rng(4))
    x = _unit(rng, 10)
    first = g.posterior(g.encode(x))
    np.testing.assert_allclose(first.sum(axis=1), 1, rtol=1e-5)
    y = _unit(rng, 10)
    after_x = g.posterior(g.encode(y), advance=False)
    g.reset_sequence()
    fresh = g.posterior(g.encode(y), advance=False)
    assert not np.allclose(after_x, fresh)  # the previous frame's belief shaped the prior
    g.posterior(g.encode(y))  # a new sequence of 10 positions
    with pytest.raises(ValueError, match="patch positions"):
        g.posterior(g.encode(_unit(rng, 5)))


def test_flat_patches_give_finite_updates():
    g = Gassom(SMALL, np.random.default_rng(5))
    x = np.zeros((20, 200), np.float32)
    enc = g.encode(x)
    assert np.isfinite(enc.responses).all() and np.isfinite(enc.errors).all()
    g.partial_fit(x, enc)
    assert np.isfinite(g.bases_).all()


def test_schedules_decay_and_config_is_validated():
    g = Gassom(SMALL, np.random.default_rng(6))
    lr0, w0 = g.learning_rate(), g.neighbourhood_width()
    g.n_updates_ = 100_000
    assert g.learning_rate() < lr0 / 10 and g.neighbourhood_width() < w0 / 5
    with pytest.raises(ValueError, match="map_shape"):
        GassomConfig(n_subspaces=10, map_shape=(3, 3))
    with pytest.raises(ValueError, match="shape"):
        g.encode(np.zeros((3, 100)))
