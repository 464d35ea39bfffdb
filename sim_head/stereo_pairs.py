"""The stereo-pair ("Tsukuba") environment: eye movements as sub-windows moving over a stereo pair.

Following the paper's Tsukuba environment, the left eye looks at the left fixation
``(fx, fy)`` of the left image and the right eye at ``(fx - shift, fy)`` of the right image: both
fixations share a row and the horizontal offset ``shift`` (integer pixels) plays the vergence
angle. With the disparity convention of :mod:`sim_head.pairs_dataset` the eyes fixate the same
scene point when ``shift`` equals the true disparity at the left fixation, and the retinal
disparity is ``shift - disparity[fy, fx]`` (the vergence error, in pixels).

Eye images are ``eye_size`` windows (default 320x240) with the fixation at pixel
``(W // 2, H // 2)``, the same centre convention as the head's cameras. Where a window leaves the
image it is padded with zeros (``pad_mode="constant"``, default: padding carries no binocular
structure) or mirrored (``"reflect"``). Saccades clamp the left fixation so that the 220x220
coarse vergence window of both eyes stays inside the pair for the current shift; vergence
movements within a fixation are not clamped that way (the padding covers them), only the shift
itself is clamped to ``shift_limits``.

:class:`StereoPairSimulator` implements the ``StereoRig`` protocol of ``docs/architecture.md``;
:class:`StereoPairEnv` is the Gymnasium environment ``sim_head/StereoPairs-v0`` around it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from sim_head.pairs_dataset import SPLITS, DiskPairs, PairSource, StereoPair

__all__ = [
    "VERGENCE_ACTIONS_PX", "StereoPairConfig", "StereoPairEnv", "StereoPairSimulator",
    "central_correlation",
]  # fmt: skip

VERGENCE_ACTIONS_PX: tuple[float, ...] = (
    -16.0,
    -8.0,
    -4.0,
    -2.0,
    -1.0,
    0.0,
    1.0,
    2.0,
    4.0,
    8.0,
    16.0,
)


@dataclass(frozen=True)
class StereoPairConfig:
    """Hyper-parameters of the stereo-pair rig.

    Attributes
    ----------
    eye_size : (W, H) of the eye images.
    coarse_window : side of the coarse vergence window kept inside the pair at saccades.
    shift_limits : (min, max) shift in pixels.
    pad_mode : "constant" (zeros) or "reflect", for windows leaving the image.
    reset_disparity_range : retinal disparity after ``reset`` is uniform in this integer range.
    test_disparities : initial retinal disparities of the Fig. 5 protocol, in pixels.
    test_inputs_per_disparity : random test fixations per initial disparity (paper: 100).
    test_max_disparity_spread : if set, test fixations are only drawn where the true disparity
        of the central ``test_window`` x ``test_window`` pixels (the fine vergence window)
        spreads by at most this many pixels, i.e. the fixated surface fills the fine window.
        None (default, the paper's protocol): any fixation with known disparity. At a depth
        edge the window-based reward has no single right vergence, so the RMSE there measures
        which surface the policy picks rather than how well it verges.
    test_max_disparity_step : if set, test fixations are only drawn where no two neighbouring
        pixels of the central ``test_window`` window differ in true disparity by more than this
        many pixels: no depth edge in the fine window, while a slanted surface (a floor, a
        table) passes. None (default, the paper's protocol): no such condition.
    test_window : side of that window in pixels.
    max_fixation_tries : rejection-sampling budget for a fixation with known disparity.
    """

    eye_size: tuple[int, int] = (320, 240)
    coarse_window: int = 220
    shift_limits: tuple[int, int] = (-128, 256)
    pad_mode: str = "constant"
    reset_disparity_range: tuple[int, int] = (-20, 20)
    test_disparities: tuple[int, ...] = tuple(range(-20, 21, 2))
    test_inputs_per_disparity: int = 100
    test_max_disparity_spread: float | None = None
    test_max_disparity_step: float | None = None
    test_window: int = 55
    max_fixation_tries: int = 1000

    def __post_init__(self) -> None:
        w, h = self.eye_size
        if w < self.coarse_window or h < self.coarse_window or self.coarse_window < 1:
            msg = (
                f"expected eye_size (W, H) at least coarse_window={self.coarse_window} on both "
                f"sides, got {self.eye_size}"
            )
            raise ValueError(msg)
        if self.shift_limits[0] > self.shift_limits[1]:
            msg = f"expected shift_limits (min, max) with min <= max, got {self.shift_limits}"
            raise ValueError(msg)
        if self.pad_mode not in ("constant", "reflect"):
            msg = f"expected pad_mode 'constant' or 'reflect', got {self.pad_mode!r}"
            raise ValueError(msg)
        if self.test_inputs_per_disparity < 1 or not self.test_disparities:
            msg = (
                "expected test_inputs_per_disparity >= 1 and at least one test disparity, got "
                f"{self.test_inputs_per_disparity} and {self.test_disparities}"
            )
            raise ValueError(msg)
        spread, step = self.test_max_disparity_spread, self.test_max_disparity_step
        if (spread is not None and not spread >= 0) or (step is not None and not step >= 0) \
                or self.test_window < 1:
            msg = (
                "expected test_max_disparity_spread and test_max_disparity_step >= 0 or None "
                f"and test_window >= 1, got {spread}, {step} and {self.test_window}"
            )
            raise ValueError(msg)
        if self.reset_disparity_range[0] > self.reset_disparity_range[1]:
            msg = (
                "expected reset_disparity_range (lo, hi) with lo <= hi, got "
                f"{self.reset_disparity_range}"
            )
            raise ValueError(msg)


def _window(image: np.ndarray, cx: int, cy: int, w: int, h: int, pad_mode: str) -> np.ndarray:
    """The (h, w) window of ``image`` with pixel (cx, cy) at (w // 2, h // 2), padded outside."""
    x0, y0 = cx - w // 2, cy - h // 2
    rows, cols = image.shape
    if x0 >= 0 and y0 >= 0 and x0 + w <= cols and y0 + h <= rows:
        return image[y0 : y0 + h, x0 : x0 + w].copy()
    sx0, sy0 = min(max(x0, 0), cols), min(max(y0, 0), rows)
    sx1, sy1 = max(min(x0 + w, cols), sx0), max(min(y0 + h, rows), sy0)
    inside = image[sy0:sy1, sx0:sx1]
    pads = ((sy0 - y0, y0 + h - sy1), (sx0 - x0, x0 + w - sx1))
    if (
        pad_mode == "reflect"
        and inside.size
        and all(p <= n - 1 for pair, n in zip(pads, inside.shape) for p in pair)
    ):
        return np.pad(inside, pads, mode="reflect")
    return np.pad(inside, pads, mode="constant")


class StereoPairSimulator:
    """Sub-window eyes over stereo pairs with ground-truth disparity (``StereoRig``).

    Parameters
    ----------
    source : PairSource
        Train and test pairs, e.g. :class:`~sim_head.pairs_dataset.DiskPairs` or
        :class:`~sim_head.pairs_dataset.TsukubaLikePairs`.
    config : StereoPairConfig
    seed : int
        Seeds the generator for pair choice, fixations and reset disparities.
    """

    vergence_actions: tuple[float, ...] = VERGENCE_ACTIONS_PX
    vergence_unit: str = "px"

    def __init__(
        self, source: PairSource, config: StereoPairConfig | None = None, seed: int = 0
    ) -> None:
        self.source = source
        self.config = config or StereoPairConfig()
        self._rng = np.random.default_rng(seed)
        self._split = "train"
        self._index = -1
        self._pair: StereoPair | None = None
        self._fx = self._fy = 0
        self._shift = 0
        self.reset()

    @classmethod
    def from_directory(
        cls,
        root: str | os.PathLike,
        config: StereoPairConfig | None = None,
        seed: int = 0,
        **kwargs: Any,
    ) -> StereoPairSimulator:
        """A simulator over a dataset on disk (``kwargs`` go to :class:`DiskPairs`)."""
        return cls(DiskPairs(root, **kwargs), config, seed)

    # ------------------------------------------------------------------ state
    @property
    def pair(self) -> StereoPair:
        """The current stereo pair."""
        assert self._pair is not None  # set in __init__ via reset()
        return self._pair

    @property
    def split(self) -> str:
        """Split of the current pair."""
        return self._split

    @property
    def fixation(self) -> tuple[int, int]:
        """Left fixation (x, y) in pixels of the current pair."""
        return self._fx, self._fy

    @property
    def shift(self) -> int:
        """Horizontal offset of the right fixation: right x = left x - shift."""
        return self._shift

    def true_disparity(self) -> float:
        """Ground-truth disparity at the left fixation (NaN if unknown)."""
        return float(self.pair.disparity[self._fy, self._fx])

    def vergence(self) -> float:
        """The current shift in pixels (the rig's vergence state, not ground truth)."""
        return float(self._shift)

    def vergence_error(self) -> float:
        """Retinal disparity ``shift - true disparity`` in pixels (ground truth, eval only)."""
        return float(self._shift - self.true_disparity())

    def ground_truth(self) -> dict[str, Any]:
        """Ground truth for evaluation: disparities in pixels, fixation and pair identity."""
        return {
            "true_disparity": self.true_disparity(),
            "retinal_disparity": self.vergence_error(),
            "shift": self._shift,
            "fixation": (self._fx, self._fy),
            "split": self._split,
            "pair_index": self._index,
            "pair_name": self.pair.name,
        }

    def get_state(self) -> dict[str, Any]:
        """Everything the next frames depend on, as plain JSON-able values: the generator,
        the current pair (split and index; pairs are a fixed function of them), the fixation
        and the shift."""
        return {"rng": self._rng.bit_generator.state, "split": self._split,
                "index": int(self._index), "fixation": [int(self._fx), int(self._fy)],
                "shift": int(self._shift)}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output into a simulator over the same pair source."""
        self._load(state["split"], int(state["index"]))
        self._rng.bit_generator.state = state["rng"]
        self._fx, self._fy = (int(v) for v in state["fixation"])
        self._shift = int(state["shift"])

    # ------------------------------------------------------------------ StereoRig
    def reset(self, seed: int | None = None) -> None:
        """New random training pair and fixation; retinal disparity uniform in the reset range."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._index, self._shift = -1, 0  # the new state must not depend on the old one
        self.randomize_scene("train")
        lo, hi = self.config.reset_disparity_range
        offset = int(self._rng.integers(lo, hi + 1))
        self._set_shift(round(self.true_disparity()) + offset)
        self._fx, self._fy = self._clamp_fixation(self._fx, self._fy)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) uint8 eye images of shape (H, W), fixations at their centres."""
        w, h = self.config.eye_size
        mode = self.config.pad_mode
        left = _window(self.pair.left, self._fx, self._fy, w, h, mode)
        right = _window(self.pair.right, self._fx - self._shift, self._fy, w, h, mode)
        return left, right

    def saccade_view(self) -> tuple[np.ndarray, np.ndarray, int]:
        """The paper's saccade input: the largest equally sized, aligned sub-windows of the pair.

        Left columns ``[max(s, 0), W + min(s, 0))`` and right columns
        ``[max(-s, 0), W - max(s, 0))`` for shift ``s``, so a scene point at the current
        retinal disparity sits at the same pixel in both (the caller down-samples them x4 for
        the coarse saliency maps).

        Returns
        -------
        left, right : (H, W - |s|) uint8
        x0 : int
            Left-image column of the sub-windows' column 0. Sub-window pixel ``(c, r)`` is eye
            pixel ``(c + x0 - fx + W_eye // 2, r - fy + H_eye // 2)`` for :meth:`saccade_to_pixel`.
        """
        s = self._shift
        cols = self.pair.shape[1]
        x0 = max(s, 0)
        left = self.pair.left[:, x0 : cols + min(s, 0)]
        right = self.pair.right[:, max(-s, 0) : cols - x0]
        return left, right, x0

    def apply_vergence_delta(self, delta: float) -> None:
        """Change the shift by ``delta`` pixels (rounded), clamped to ``shift_limits``."""
        delta = float(delta)
        if not np.isfinite(delta):
            msg = f"expected a finite vergence delta in px, got {delta}"
            raise ValueError(msg)
        self._set_shift(self._shift + round(delta))

    def saccade_to_pixel(self, u: float, v: float) -> None:
        """Move the left fixation to pixel (u, v) of the current left eye image; shift kept.

        The new fixation is clamped so both eyes' coarse windows stay inside the pair.
        """
        u, v = float(u), float(v)
        if not (np.isfinite(u) and np.isfinite(v)):
            msg = f"expected finite saccade target pixel (u, v), got ({u}, {v})"
            raise ValueError(msg)
        w, h = self.config.eye_size
        fx = self._fx + round(u) - w // 2
        fy = self._fy + round(v) - h // 2
        self._fx, self._fy = self._clamp_fixation(fx, fy)

    def set_fixation(self, fx: float, fy: float, shift: float) -> None:
        """Absolute left fixation (x, y) and shift in pixels (rounded, then clamped)."""
        fx, fy, shift = float(fx), float(fy), float(shift)
        if not all(map(math.isfinite, (fx, fy, shift))):
            msg = f"expected finite fixation x, y and shift, got ({fx}, {fy}, {shift})"
            raise ValueError(msg)
        self._set_shift(round(shift))
        self._fx, self._fy = self._clamp_fixation(round(fx), round(fy))

    def randomize_scene(self, split: str = "train") -> None:
        """Switch to another random pair of ``split`` and a random fixation; the shift is kept."""
        if split not in SPLITS:
            msg = f"expected split 'train' or 'test', got {split!r}"
            raise ValueError(msg)
        n = self.source.count(split)
        if n == 0:
            msg = f"expected at least one {split} pair in the source, got none"
            raise ValueError(msg)
        if n > 1 and split == self._split and self._index >= 0:
            index = int(self._rng.integers(n - 1))
            index += index >= self._index  # never the current pair again
        else:
            index = int(self._rng.integers(n))
        self._load(split, index)
        self._set_shift(self._shift)
        self._fx, self._fy = self._random_fixation(self._rng, self.pair, (self._shift, self._shift))

    def test_conditions(self, rng: np.random.Generator) -> Iterator[Callable[[], None]]:
        """Fig. 5 set-ups: random fixations on test pairs, each at every test disparity.

        ``test_inputs_per_disparity`` fixations are drawn (from a child of ``rng``, so the caller
        may use ``rng`` between set-ups); calling a yielded set-up loads its pair and sets the
        fixation and the shift so the retinal disparity is the condition's initial disparity.
        Set-ups come grouped by test pair, each pair with all its fixations and disparities.
        Shifts are whole pixels, so where the true disparity is fractional the initial retinal
        disparity is the condition's value minus that fraction (at most 0.5 px off). Each set-up
        carries ``condition``: ``pair`` (the test pair's index), ``pair_name`` (its name, which
        tells the pairs of different seeds apart), ``fixation_x``, ``fixation_y``
        (left-image pixel) and ``initial_disparity_px``.
        """
        local = np.random.default_rng(rng.integers(2**63))
        n_test = self.source.count("test")
        if n_test == 0:
            msg = "expected test pairs in the source for the test protocol, got none"
            raise ValueError(msg)
        d_lo, d_hi = min(self.config.test_disparities), max(self.config.test_disparities)
        # pair-major order: consecutive set-ups share a pair, so each is loaded once per pass
        indices = np.sort(local.integers(n_test, size=self.config.test_inputs_per_disparity))
        for index in map(int, indices):
            pair = self._checked("test", index)
            fx, fy = self._random_fixation(local, pair, (d_lo, d_hi), relative=True)
            for d in self.config.test_disparities:
                setup = partial(self._set_condition, index, fx, fy, int(d))
                setup.condition = {"pair": index, "pair_name": pair.name,
                                   "fixation_x": int(fx), "fixation_y": int(fy),
                                   "initial_disparity_px": int(d)}
                yield setup

    # ------------------------------------------------------------------ helpers
    def _set_condition(self, index: int, fx: int, fy: int, disparity: int) -> None:
        self._load("test", index)
        self._fx, self._fy = fx, fy
        self._set_shift(round(self.true_disparity()) + disparity)

    def _checked(self, split: str, index: int) -> StereoPair:
        pair = self.source.get(split, index)
        rows, cols = pair.shape
        c = self.config.coarse_window
        if rows < c or cols < c:
            msg = f"expected pairs of at least {c}x{c} px, got {pair.name} of {cols}x{rows}"
            raise ValueError(msg)
        return pair

    def _load(self, split: str, index: int) -> None:
        self._pair, self._split, self._index = self._checked(split, index), split, index

    def _shift_bounds(self, pair: StereoPair) -> tuple[int, int]:
        """Shift limits, narrowed so a coarse window fits in both images of ``pair``."""
        lo, hi = self.config.shift_limits
        room = pair.shape[1] - self.config.coarse_window
        return max(lo, -room), min(hi, room)

    def _set_shift(self, shift: int) -> None:
        lo, hi = self._shift_bounds(self.pair)
        self._shift = int(min(max(shift, lo), hi))

    def _fixation_box(
        self, pair: StereoPair, shift_lo: int, shift_hi: int
    ) -> tuple[int, int, int, int]:
        """Inclusive (x_lo, x_hi, y_lo, y_hi) keeping both coarse windows inside for the shifts."""
        rows, cols = pair.shape
        half = self.config.coarse_window // 2
        rest = self.config.coarse_window - half
        return half + max(0, shift_hi), cols - rest + min(0, shift_lo), half, rows - rest

    def _clamp_fixation(self, fx: int, fy: int) -> tuple[int, int]:
        x_lo, x_hi, y_lo, y_hi = self._fixation_box(self.pair, self._shift, self._shift)
        return int(min(max(fx, x_lo), x_hi)), int(min(max(fy, y_lo), y_hi))

    def _uniform_window(self, pair: StereoPair, fx: int, fy: int) -> bool:
        """Whether the test window at (fx, fy) is one surface (``test_max_disparity_spread``)
        and holds no depth edge (``test_max_disparity_step``)."""
        spread, step = self.config.test_max_disparity_spread, self.config.test_max_disparity_step
        if spread is None and step is None:
            return True
        half = self.config.test_window // 2
        x0, y0 = max(fx - half, 0), max(fy - half, 0)
        size = self.config.test_window
        win = pair.disparity[y0 : fy - half + size, x0 : fx - half + size]
        if not np.all(np.isfinite(win)):
            return False
        if spread is not None and float(win.max() - win.min()) > spread:
            return False
        if step is not None:
            jump = max(float(np.abs(np.diff(win, axis=0)).max(initial=0.0)),
                       float(np.abs(np.diff(win, axis=1)).max(initial=0.0)))
            if jump > step:
                return False
        return True

    def _random_fixation(
        self,
        rng: np.random.Generator,
        pair: StereoPair,
        shifts: tuple[int, int],
        relative: bool = False,
    ) -> tuple[int, int]:
        """A uniform fixation with known disparity whose coarse windows fit for ``shifts``.

        With ``relative`` the shifts are retinal disparities, i.e. relative to the true
        disparity at the candidate fixation, and must not be clamped by the shift limits.
        """
        b_lo, b_hi = self._shift_bounds(pair)
        x_lo, x_hi, y_lo, y_hi = self._fixation_box(pair, *((0, 0) if relative else shifts))
        for _ in range(self.config.max_fixation_tries if x_lo <= x_hi else 0):
            fx, fy = int(rng.integers(x_lo, x_hi + 1)), int(rng.integers(y_lo, y_hi + 1))
            d = float(pair.disparity[fy, fx])
            if not np.isfinite(d):
                continue
            if relative:
                lo, hi = round(d) + shifts[0], round(d) + shifts[1]
                box = self._fixation_box(pair, lo, hi)
                if lo < b_lo or hi > b_hi or not box[0] <= fx <= box[1]:
                    continue
                if not self._uniform_window(pair, fx, fy):
                    continue
            return fx, fy
        kind = "retinal disparities" if relative else "shifts"
        msg = (
            f"{pair.name}: found no fixation with known disparity whose "
            f"{self.config.coarse_window} px windows fit for {kind} {shifts} in "
            f"{self.config.max_fixation_tries} tries"
        )
        raise ValueError(msg)


class StereoPairEnv(gymnasium.Env):
    """Gymnasium environment ``sim_head/StereoPairs-v0`` around :class:`StereoPairSimulator`.

    Observation ``{"left", "right"}``: uint8 (H, W) eye images. Action ``Box(3)``:
    ``[fix_x, fix_y, shift]`` absolute pixels of the current pair (rounded; the fixation is
    clamped like a saccade). Reward: ``-|retinal disparity|`` in pixels, a ground-truth signal for
    RL baselines (the AEC agent computes its own intrinsic reward); 0 where the disparity is
    unknown. Episodes are truncated after ``episode_frames`` steps (paper: a pair every 300
    frames). ``info`` is :meth:`StereoPairSimulator.ground_truth`.

    Parameters
    ----------
    root : path, optional
        Dataset on disk; without it a Tsukuba-like set is generated (``n_train``, ``n_test``
        pairs from ``dataset_seed``).
    source : PairSource, optional
        Any pair source instead of ``root``.
    config : StereoPairConfig, optional
    episode_frames : int
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        root: str | os.PathLike | None = None,
        *,
        source: PairSource | None = None,
        config: StereoPairConfig | None = None,
        dataset_seed: int = 0,
        n_train: int = 100,
        n_test: int = 20,
        episode_frames: int = 300,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            msg = f"expected render_mode None (observations are the images), got {render_mode!r}"
            raise ValueError(msg)
        if root is not None and source is not None:
            msg = "expected either root or source, got both"
            raise ValueError(msg)
        if episode_frames < 1:
            msg = f"expected episode_frames >= 1, got {episode_frames}"
            raise ValueError(msg)
        if source is None and root is not None:
            source = DiskPairs(root)
        elif source is None:
            from sim_head.pairs_dataset import TsukubaLikePairs  # needs the scene renderer

            source = TsukubaLikePairs(n_train=n_train, n_test=n_test, seed=dataset_seed)
        self.sim = StereoPairSimulator(source, config)
        self.episode_frames = episode_frames
        w, h = self.sim.config.eye_size
        eye = spaces.Box(0, 255, shape=(h, w), dtype=np.uint8)
        self.observation_space = spaces.Dict({"left": eye, "right": eye})
        rows, cols = source.max_shape()
        s_lo, s_hi = self.sim.config.shift_limits
        self.action_space = spaces.Box(
            low=np.array([0, 0, s_lo], dtype=np.float32),
            high=np.array([cols - 1, rows - 1, s_hi], dtype=np.float32),
            dtype=np.float32,
        )
        self._steps = 0

    def _obs(self) -> dict[str, np.ndarray]:
        left, right = self.sim.render()
        return {"left": left, "right": right}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """New training pair and fixation; the simulator is seeded from ``self.np_random``."""
        super().reset(seed=seed)
        self.sim.reset(seed=int(self.np_random.integers(2**63)))
        self._steps = 0
        return self._obs(), self.sim.ground_truth()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Fixate ``[fix_x, fix_y, shift]`` and return the new eye images."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3,) or not np.all(np.isfinite(action)):
            msg = f"expected a finite action [fix_x, fix_y, shift] of shape (3,), got {action!r}"
            raise ValueError(msg)
        self.sim.set_fixation(*action)
        self._steps += 1
        error = self.sim.vergence_error()
        reward = -abs(error) if np.isfinite(error) else 0.0
        truncated = self._steps >= self.episode_frames
        return self._obs(), float(reward), False, truncated, self.sim.ground_truth()


def central_correlation(left: np.ndarray, right: np.ndarray, size: int = 55) -> float:
    """Pixel correlation of the central ``size`` x ``size`` windows: high when the eyes fixate."""
    h, w = left.shape
    y0, x0 = h // 2 - size // 2, w // 2 - size // 2
    a = left[y0 : y0 + size, x0 : x0 + size].astype(np.float64).ravel()
    b = right[y0 : y0 + size, x0 : x0 + size].astype(np.float64).ravel()
    return float(np.corrcoef(a, b)[0, 1])


def main(n_pairs: int = 5, n_frames: int = 200, seed: int = 0) -> None:
    """Benchmark: ``python -m sim_head.stereo_pairs`` prints ``name: value`` lines.

    Generation costs on the default 640x480 Tsukuba-like set (first use, with texture loading,
    and warm), the per-frame eye-window cost, and how well
    ``shift = round(true disparity)`` aligns the central 55x55 windows (median correlation over
    random fixations, aligned and 4 px off; fixations on occlusion edges included).
    """
    import time

    from sim_head.pairs_dataset import TsukubaLikePairs

    source = TsukubaLikePairs(n_train=n_pairs, n_test=1, seed=seed)
    gen_ms = []
    for i in range(n_pairs):
        t0 = time.perf_counter()
        source.get("train", i)
        gen_ms.append(1e3 * (time.perf_counter() - t0))
    warm_ms = []  # textures now cached by the bank: the steady-state cost of a new pair
    for i in range(n_pairs):
        t0 = time.perf_counter()
        source.render("train", i)
        warm_ms.append(1e3 * (time.perf_counter() - t0))
    rng = np.random.default_rng(seed)
    sim = StereoPairSimulator(source, seed=seed)
    render_ms, aligned, off = [], [], []
    for k in range(n_frames):
        if k % 10 == 0:
            sim.randomize_scene("train")
        sim.set_fixation(*sim.fixation, shift=round(sim.true_disparity()))
        t0 = time.perf_counter()
        left, right = sim.render()
        render_ms.append(1e3 * (time.perf_counter() - t0))
        if k % 10 == 0:
            aligned.append(central_correlation(left, right))
            sim.apply_vergence_delta(4)
            off.append(central_correlation(*sim.render()))
        sim.saccade_to_pixel(*rng.integers((60, 60), (260, 180)))
    print(f"pair_generate_ms_median: {np.median(gen_ms):.1f}")
    print(f"pair_generate_warm_ms_median: {np.median(warm_ms):.1f}")
    print(f"eye_render_ms_median: {np.median(render_ms):.3f}")
    print(f"aligned_corr_median: {np.median(aligned):.3f}")
    print(f"off_by_4px_corr_median: {np.median(off):.3f}")


if __name__ == "__main__":
    main()
