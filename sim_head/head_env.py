"""Gymnasium environment ``sim_head/Head-v0`` around :class:`~sim_head.head.HeadSimulator`.

Observation: ``{"left": uint8 (240, 320), "right": uint8 (240, 320)}``. Action: ``Box(3)``,
absolute ``[tilt, version, vergence]`` in radians within the joint limits (targets beyond them
are clamped by the simulator, and ``info["clamped"]`` names the clamped joints). Reward: 0.0
(the active-efficient-coding reward is computed by the learner from the images). Never
terminated; truncated after ``max_episode_steps`` steps. ``info`` is the simulator's ground
truth (evaluation only) plus ``frame_index`` and ``clamped``.

All logic lives in the simulator; this class only converts.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sim_head.head import HeadConfig, HeadSimulator, anaglyph
from sim_head.kinematics import HeadPose

__all__ = ["HeadEnv"]


class HeadEnv(gym.Env):
    """The simulated stereo head as a Gymnasium environment.

    Parameters
    ----------
    config : HeadConfig, optional
    max_episode_steps : int
        Steps after which ``truncated`` is True (300 = one scene of the paper's schedule).
    split : "train" or "test"
        Texture split of the scenes drawn by ``reset``.
    render_mode : None or "rgb_array"
        ``render()`` returns a red-cyan anaglyph (H, W, 3) uint8 of the current views.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        config: HeadConfig | None = None,
        max_episode_steps: int = 300,
        split: str = "train",
        render_mode: str | None = None,
    ) -> None:
        if not (isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps >= 1):
            msg = f"The 'max_episode_steps' parameter of HeadEnv must be an int >= 1. Got {max_episode_steps!r}."
            raise ValueError(msg)
        if split not in ("train", "test"):
            msg = f"The 'split' parameter of HeadEnv must be 'train' or 'test'. Got {split!r}."
            raise ValueError(msg)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            msg = f"The 'render_mode' parameter of HeadEnv must be None or 'rgb_array'. Got {render_mode!r}."
            raise ValueError(msg)
        self.sim = HeadSimulator(config, seed=0)
        self.max_episode_steps = int(max_episode_steps)
        self.split = split
        self.render_mode = render_mode
        h, w = self.sim.camera.shape
        image = spaces.Box(0, 255, shape=(h, w), dtype=np.uint8)
        self.observation_space = spaces.Dict({"left": image, "right": image})
        limits = self.sim.config.limits
        self.action_space = spaces.Box(
            low=limits.low().astype(np.float32), high=limits.high().astype(np.float32), dtype=np.float32
        )
        self._steps = 0
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def _observe(self) -> dict[str, np.ndarray]:
        left, right = self.sim.render()
        self._last = (left, right)
        return {"left": left.copy(), "right": right.copy()}

    def _info(self, clamped: tuple[str, ...] = ()) -> dict[str, Any]:
        info = self.sim.ground_truth()
        info["frame_index"] = self.sim.frame_index - 1
        info["clamped"] = clamped
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.sim.reset(seed=int(self.np_random.integers(0, 2**63 - 1)))
        if self.split != "train":
            self.sim.randomize_scene(self.split)
        self._steps = 0
        return self._observe(), self._info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (3,):
            msg = f"expected an action of shape (3,) [tilt, version, vergence], got shape {np.shape(action)}"
            raise ValueError(msg)
        if not np.all(np.isfinite(a)):
            msg = f"expected a finite action [tilt, version, vergence] in radians, got {a.tolist()}"
            raise ValueError(msg)
        clamped = self.sim.set_pose(HeadPose.from_array(a))
        self._steps += 1
        obs = self._observe()
        truncated = self._steps >= self.max_episode_steps
        return obs, 0.0, False, truncated, self._info(clamped)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        left, right = self._last if self._last is not None else self.sim.images()
        return anaglyph(left, right)

    def close(self) -> None:
        self.sim.close()
