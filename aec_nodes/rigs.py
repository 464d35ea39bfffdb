"""The rigs the in-process driver and the evaluation train and test on, by name.

:func:`make_rig` builds a :class:`aec_nodes.stereo_rig.StereoRig`: the simulated head, the
stereo-pair environment over generated Tsukuba-like pairs, or :class:`SyntheticPlaneRig`
(frontoparallel 1/f planes, no simulator), with the learning ranges below.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from aec_nodes.stereo_rig import StereoRig
from sim_head.kinematics import HEAD_VERGENCE_LIMITS_DEG
from sim_head.stereo_pairs import VERGENCE_ACTIONS_PX

__all__ = [
    "PAIRS_SHIFT_LIMITS",
    "SyntheticPlaneRig",
    "make_rig",
    "pairs_rig_kwargs",
    "pink_texture",
]

# The generated pairs' true disparities are 14 px (background, 2.5 m) to ~70 px (planes at
# 0.5 m); the Fig. 5 test starts +-20 px from them. A margin of ~20 px on either side, like
# the head's range, keeps an untrained policy near inputs that carry a disparity signal.
PAIRS_SHIFT_LIMITS = (-8, 90)
SYNTHETIC_SHIFT_LIMIT = 40  # SyntheticPlaneRig's default |shift| clamp, px


def pink_texture(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A 1/f ("pink") noise texture, uint8 full range: natural-image amplitude spectrum."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    spec = np.fft.rfft2(rng.standard_normal((h, w))) / f
    spec[0, 0] = 0.0
    img = np.fft.irfft2(spec, s=(h, w))
    lo, hi = np.percentile(img, [0.5, 99.5])
    return (np.clip((img - lo) / (hi - lo), 0, 1) * 255).astype(np.uint8)


class SyntheticPlaneRig:
    """A ``StereoRig`` of frontoparallel 1/f planes: the fastest vergence-learning testbed.

    Every fixation (saccade or scene change) shows a new random texture of the split at a new
    random integer true disparity ``d``; the eyes are windows of it, the right one displaced
    by the retinal disparity ``r = shift - d`` pixels with the stereo pairs' sign (right pixel
    ``c`` shows left pixel ``c - r``, as in ``sim_head.stereo_pairs``), so a policy learned on
    one rig means the same on the other. Vergence (the shift) is kept across
    saccades, so a saccade leaves a random retinal disparity as on a real head. Saccade
    targets are ignored (the plane is uniform).

    Parameters
    ----------
    seed : generator for textures and fixations.
    eye_size : (H, W) of the eye images.
    disparity_range : true disparities, uniform integers in [-r, r].
    shift_limit : |shift| is clamped to this many pixels.
    n_train, n_test : texture bank sizes (disjoint).
    test_disparities : initial retinal disparities of the Fig. 5 test.
    test_inputs : test textures/positions per initial disparity.
    """

    vergence_actions: tuple[float, ...] = VERGENCE_ACTIONS_PX
    vergence_unit: str = "px"

    def __init__(
        self,
        seed: int = 0,
        *,
        eye_size: tuple[int, int] = (240, 320),
        disparity_range: int = 20,
        shift_limit: int = SYNTHETIC_SHIFT_LIMIT,
        n_train: int = 16,
        n_test: int = 8,
        test_disparities: tuple[int, ...] = tuple(range(-20, 21, 2)),
        test_inputs: int = 20,
    ) -> None:
        self.eye_size = eye_size
        self.disparity_range = int(disparity_range)
        self.shift_limit = int(shift_limit)
        self.test_disparities = tuple(int(d) for d in test_disparities)
        self.test_inputs = int(test_inputs)
        self._margin = self.shift_limit + self.disparity_range
        h, w = eye_size
        self._tex_shape = (h + 64, w + 2 * self._margin + 64)
        self._bank_seed = seed
        self._counts = {"train": int(n_train), "test": int(n_test)}
        self._cache: dict[tuple[str, int], np.ndarray] = {}
        self.reset(seed)

    def _texture(self, split: str, index: int) -> np.ndarray:
        """Texture ``index`` of ``split``: a pure function of (seed, split, index), made lazily."""
        key = (split, index)
        t = self._cache.get(key)
        if t is None:
            rng = np.random.default_rng([self._bank_seed, 7, split == "test", index])
            t = self._cache[key] = pink_texture(self._tex_shape, rng)
        return t

    def reset(self, seed: int | None = None) -> None:
        """New generator (if seeded), zero shift, a random training fixation."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.shift = 0
        self.randomize_scene("train")

    def get_state(self) -> dict[str, Any]:
        """The generator, the shift and the current plane, as plain JSON-able values."""
        return {"rng": self._rng.bit_generator.state, "shift": int(self.shift),
                "plane": [self.split, int(self.texture), int(self.y), int(self.x),
                          int(self.disparity)]}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output into a rig of the same construction."""
        self._rng.bit_generator.state = state["rng"]
        self.shift = int(state["shift"])
        split, *plane = state["plane"]
        self._set(split, *(int(v) for v in plane))

    def _place(self, rng: np.random.Generator, split: str) -> tuple[int, int, int, int]:
        tex = int(rng.integers(self._counts[split]))
        t = self._texture(split, tex)
        h, w = self.eye_size
        y = int(rng.integers(0, t.shape[0] - h + 1))
        x = int(rng.integers(self._margin, t.shape[1] - w - self._margin + 1))
        d = int(rng.integers(-self.disparity_range, self.disparity_range + 1))
        return tex, y, x, d

    def _set(self, split: str, tex: int, y: int, x: int, d: int) -> None:
        self.split, self.texture, self.y, self.x, self.disparity = split, tex, y, x, d

    def randomize_scene(self, split: str = "train") -> None:
        """New texture, position and true disparity from ``split``; the shift is kept."""
        if split not in self._counts:
            raise ValueError(f"expected split 'train' or 'test', got {split!r}")
        self._set(split, *self._place(self._rng, split))

    def saccade_to_pixel(self, u: float, v: float) -> None:
        """A new plane (the target pixel is irrelevant on a uniform plane); shift kept."""
        self._set(self.split, *self._place(self._rng, self.split))

    def apply_vergence_delta(self, delta: float) -> None:
        """Shift += delta (rounded), clamped to +-shift_limit."""
        if not np.isfinite(delta):
            raise ValueError(f"expected a finite vergence delta in px, got {delta}")
        self.shift = int(np.clip(self.shift + round(float(delta)), -self.shift_limit,
                                 self.shift_limit))

    def vergence(self) -> float:
        """The current shift in pixels."""
        return float(self.shift)

    def vergence_error(self) -> float:
        """Retinal disparity ``shift - true disparity``, px."""
        return float(self.shift - self.disparity)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) uint8 windows, the right one displaced by the retinal disparity."""
        t = self._texture(self.split, self.texture)
        h, w = self.eye_size
        r = self.shift - self.disparity
        left = t[self.y : self.y + h, self.x : self.x + w]
        right = t[self.y : self.y + h, self.x - r : self.x - r + w]
        return left, right

    def test_conditions(self, rng: np.random.Generator) -> Iterator[Callable[[], None]]:
        """``test_inputs`` random test planes, each at every initial retinal disparity (each
        set-up's ``condition``: ``texture``, ``disparity_px``, ``initial_disparity_px``)."""
        for _ in range(self.test_inputs):
            tex, y, x, d = self._place(rng, "test")
            for r0 in self.test_disparities:
                setup = partial(self._condition, tex, y, x, d, r0)
                setup.condition = {"texture": int(tex), "disparity_px": int(d),
                                   "initial_disparity_px": int(r0)}
                yield setup

    def _condition(self, tex: int, y: int, x: int, d: int, r0: int) -> None:
        self._set("test", tex, y, x, d)
        self.shift = d + r0


def pairs_rig_kwargs(n_planes: int | None) -> dict[str, Any]:
    """``make_rig`` keywords for generated pairs of ``n_planes`` planes (None: the default set)."""
    if n_planes is None:
        return {}
    from sim_head.pairs_dataset import TsukubaLikeConfig

    default = TsukubaLikeConfig()
    return {"config": replace(default, scene=replace(default.scene, n_planes=n_planes))}


def vergence_range(env: str) -> tuple[float, float]:
    """The vergence range ``make_rig(env)`` clamps to, in rig units (head: degrees; pairs
    and synthetic: pixels of shift): the range of a policy's vergence code."""
    if env == "head":
        return tuple(float(v) for v in HEAD_VERGENCE_LIMITS_DEG)
    if env == "pairs":
        return tuple(float(v) for v in PAIRS_SHIFT_LIMITS)
    if env == "synthetic":
        return (-float(SYNTHETIC_SHIFT_LIMIT), float(SYNTHETIC_SHIFT_LIMIT))
    raise ValueError(f"expected env 'head', 'pairs' or 'synthetic', got {env!r}")


def make_rig(env: str, seed: int = 0, *, world: str | None = None,
             test_max_disparity_spread: float | None = None,
             test_max_disparity_step: float | None = None, **kwargs: Any) -> StereoRig:
    """A ``StereoRig`` by name: "head" (``sim_head.head.HeadSimulator``), "pairs"
    (``StereoPairSimulator`` over rendered Tsukuba-like pairs) or "synthetic"
    (:class:`SyntheticPlaneRig`, no simulator needed).

    ``world`` (head and pairs): a world of ``sim_head.worlds`` (e.g. "head_natural"), whose
    keywords are added to ``kwargs`` (a keyword of both is an error); None = the rig's
    defaults, which are the control worlds. ``test_max_disparity_spread`` (pairs only): test
    fixations only where the fixated surface fills the fine window
    (``StereoPairConfig.test_max_disparity_spread``); ``test_max_disparity_step`` (pairs only):
    test fixations only where the fine window holds no depth edge
    (``StereoPairConfig.test_max_disparity_step``); None = the world's test (``World.test``;
    without a world, or for a world without one, the paper's protocol), ``math.inf`` = any
    fixation (the paper's protocol) whatever the world. ``kwargs`` go to the rig (synthetic),
    the pair source (pairs) or ``HeadConfig``.
    """
    for name, value in (("test_max_disparity_spread", test_max_disparity_spread),
                        ("test_max_disparity_step", test_max_disparity_step)):
        if value is not None and env != "pairs":
            raise ValueError(f"expected {name} only for env 'pairs', got env {env!r}")
    if world is not None:
        from sim_head.worlds import get_world

        named = get_world(world, env)
        world_kwargs = named.rig_kwargs()
        if test_max_disparity_spread is None:
            test_max_disparity_spread = named.test.get("test_max_disparity_spread")
        if test_max_disparity_step is None:
            test_max_disparity_step = named.test.get("test_max_disparity_step")
        both = sorted(set(world_kwargs) & set(kwargs))
        if both:
            raise ValueError(f"expected either world {world!r} or the keywords {both}, got both")
        kwargs = {**world_kwargs, **kwargs}
    # inf: no limit, the paper's protocol (None to the rig, which then checks nothing)
    if test_max_disparity_spread == math.inf:
        test_max_disparity_spread = None
    if test_max_disparity_step == math.inf:
        test_max_disparity_step = None
    if env == "synthetic":
        return SyntheticPlaneRig(seed=seed, **kwargs)
    if env == "pairs":
        from sim_head.pairs_dataset import TsukubaLikePairs
        from sim_head.stereo_pairs import StereoPairConfig, StereoPairSimulator

        # A vergence range like the head's (PAIRS_SHIFT_LIMITS): with the rig's wide default a
        # random initial policy spends most frames with the right window off the pair, where no
        # input carries a disparity signal.
        rig_cfg = StereoPairConfig(shift_limits=PAIRS_SHIFT_LIMITS,
                                   test_max_disparity_spread=test_max_disparity_spread,
                                   test_max_disparity_step=test_max_disparity_step)
        return StereoPairSimulator(TsukubaLikePairs(seed=seed, **kwargs), rig_cfg, seed=seed)
    if env == "head":
        from sim_head.head import HeadConfig, HeadSimulator
        from sim_head.kinematics import JointLimits

        if "limits" not in kwargs:
            lo, hi = (math.radians(v) for v in HEAD_VERGENCE_LIMITS_DEG)
            kwargs["limits"] = JointLimits(vergence=(lo, hi))
        return HeadSimulator(HeadConfig(**kwargs), seed=seed)
    raise ValueError(f"expected env 'head', 'pairs' or 'synthetic', got {env!r}")
