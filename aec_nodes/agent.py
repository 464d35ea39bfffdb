"""The active-efficient-coding agent, split as the ROS graph splits it.

:class:`AecEncoder` (patches -> three GASSOMs -> pooled, scaled responses and the reward) and
:class:`VergencePolicy` (natural actor-critic plus "learn only within a fixation") share no
state: the encoder node and the vergence node each wrap one, and :class:`AecAgent` is just both
for the in-process driver. All per-frame logic lives here so the nodes and the driver run the
same code.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from aec_nodes.features import SCALINGS, RunningScaler, vergence_code
from aec_nodes.gassom import Encoding, Gassom, GassomConfig
from aec_nodes.nac import NacConfig, NaturalActorCritic
from aec_nodes.patches import SCALE_NAMES, SCALES, scale_patches, vergence_patches, wide_scale_spec
from aec_nodes.state import StateFormatError

REWARDS = ("error", "error_decrease")  # AgentConfig.reward

__all__ = [
    "REWARDS", "AgentConfig", "FrameResult", "PendingFrame", "AecEncoder", "VergencePolicy",
    "AecAgent", "vergence_kwargs",
]


@dataclass(frozen=True)
class AgentConfig:
    """Everything that defines an agent (hyper-parameters only; learned state is elsewhere).

    Attributes
    ----------
    gassom : one config for the scales' GASSOMs.
    nac : vergence policy; ``nac.n_features`` must be the number of scales (3, or 4 with
        ``wide_scale``) x ``gassom.n_subspaces``, plus ``vergence_code``.
    scaling : feature scaling of the pooled responses, "zscore" | "l2" | "none" (see
        :mod:`aec_nodes.features` and docs/deviations.md).
    scaler_rate, scaler_clip, scaler_cap : the running z-score's time constant, clip, norm cap.
    scaler_per_scale : cap each scale's block of scaled features at ``scaler_cap / sqrt(k)``
        (k scales) instead of the whole vector at ``scaler_cap``. At large vergence errors the
        coarse scale's responses move furthest from their running mean, and under the one cap
        its block, which no longer carries the error's sign, outweighs the wide scale's, which
        does; per scale, each gets the same share.
    scaler_freeze_after : stop updating the running z-score once the encoder has learned from
        this many frames (0 = never: the statistics follow the inputs throughout). Once vergence
        works the inputs' statistics collapse around zero disparity, and a drifting scaler
        changes what a fixed policy sees at large disparities.
    reward : what the policy learns from. "error" (the paper, Eq. 10): r_t = -E_avg(t).
        "error_decrease": r_t = E_avg(t-1) - E_avg(t) within a fixation. Its discounted return
        from frame t is E_avg(t) plus (1 - gamma) times the paper's: a term no action changes
        plus a positive multiple, so the best policy is the same (over an unending fixation);
        but the critic no longer has to predict how large E_avg is on a texture, which varies
        across fixations far more than vergence changes it.
    wide_scale : the down-sampling factor of a fourth, "wide" scale (even; default 12), or 0
        for the paper's three scales. The wide scale is a 20 x 20 input from a
        ``20 * wide_scale`` px window (240 px), 3 x 3 patches at the vergence stride, pooled
        and rewarded like the others. Its patches span ``10 * wide_scale`` px, so it still
        sees the sign of disparities that have left the coarse scale's patches (beyond about
        4 deg on the head); its GASSOM, features and error come after the fine scale's. Not
        in the paper: see docs/deviations.md.
    wide_in_reward : with the wide scale, whether its error joins E_avg and so the reward
        (True) or only its features feed the policy (False: the reward is the paper's
        three-scale E_avg).
    vergence_code : number of tuning curves of a population code of the current vergence
        (:func:`aec_nodes.features.vergence_code`) appended to the policy's features (default
        9), or 0 (the paper: the policy sees only the pooled responses). The code is what the
        eyes' motor state tells the policy (proprioception of the vergence joint, or an
        efference copy of its command), never the ground truth. Where no visual feature tells
        the sign of a large vergence error (a texture with no content at the scales that
        still overlap), it lets the policy learn which way a vergence near either end of its
        range usually has to go. Not in the paper: see docs/deviations.md.
    vergence_code_range : the code's range (low, high) in rig units; the default is the
        head's learning range, 0-16 deg (other rigs pass theirs:
        :func:`aec_nodes.rigs.vergence_range`, e.g. the pairs' window shift in pixels).
    wide_rate_gain : the wide GASSOM's learning rates (``lr_start``, ``lr_end``) are
        ``gassom``'s times this. A GASSOM update sums over a frame's patches, and the wide
        scale has 9 where the paper's scales have 100, so at gain 1 it learns about a
        eleventh as much per frame and its bases stay near their random start (its error
        stays at about 0.92 at every disparity). None (default) = the ratio of the patch
        counts (100 / 9), so every scale learns as much per frame.
    """

    gassom: GassomConfig = field(default_factory=GassomConfig)
    nac: NacConfig = field(default_factory=NacConfig)
    scaling: str = "zscore"
    scaler_rate: float = 1e-3
    scaler_clip: float = 5.0
    scaler_cap: float = 1.0
    scaler_freeze_after: int = 0
    scaler_per_scale: bool = False
    reward: str = "error"
    wide_scale: int = 12
    wide_in_reward: bool = True
    wide_rate_gain: float | None = None
    vergence_code: int = 9
    vergence_code_range: tuple[float, float] = (0.0, 16.0)

    @property
    def min_image_side(self) -> int:
        """The shortest image side the scales' centred windows fit in (220 px, 240 with the
        default wide scale)."""
        windows = [s.window for s in SCALES]
        if self.wide_scale:
            windows.append(wide_scale_spec(self.wide_scale).window)
        return max(windows)

    @property
    def wide_gassom(self) -> GassomConfig:
        """The wide scale's GASSOM config: ``gassom`` with its rates times the gain."""
        gain = self.wide_rate_gain
        if gain is None:
            gain = SCALES[0].positions / wide_scale_spec(self.wide_scale).positions
        g = self.gassom
        return dataclasses.replace(g, lr_start=g.lr_start * gain, lr_end=g.lr_end * gain)

    @property
    def n_pooled(self) -> int:
        """The encoder's features: the pooled responses of every scale (the policy's input
        without the vergence code)."""
        return len(self.scale_names) * self.gassom.n_subspaces

    @property
    def scale_names(self) -> tuple[str, ...]:
        """The scales in feature order: coarse, medium, fine (and wide)."""
        return SCALE_NAMES + (("wide",) if self.wide_scale else ())

    def __post_init__(self) -> None:
        if self.scaling not in SCALINGS:
            raise ValueError(f"expected scaling in {SCALINGS}, got {self.scaling!r}")
        if not (isinstance(self.scaler_freeze_after, int) and self.scaler_freeze_after >= 0):
            msg = ("The 'scaler_freeze_after' parameter of AgentConfig must be an int >= 0. "
                   f"Got {self.scaler_freeze_after!r}.")
            raise ValueError(msg)
        if self.reward not in REWARDS:
            raise ValueError(f"expected reward in {REWARDS}, got {self.reward!r}")
        if self.wide_scale:
            wide_scale_spec(self.wide_scale)  # raises on a bad factor
        gain = self.wide_rate_gain
        if gain is not None and not (isinstance(gain, (int, float)) and 0 < gain < 1e3):
            msg = ("The 'wide_rate_gain' parameter of AgentConfig must be None or a float in "
                   f"(0, 1000). Got {gain!r}.")
            raise ValueError(msg)
        k = self.vergence_code
        if not (isinstance(k, int) and not isinstance(k, bool) and (k == 0 or k >= 2)):
            msg = f"The 'vergence_code' parameter of AgentConfig must be 0 or an int >= 2. Got {k!r}."
            raise ValueError(msg)
        lo_hi = tuple(float(x) for x in (self.vergence_code_range or ()))
        if len(lo_hi) != 2 or not (np.isfinite(lo_hi).all() and lo_hi[0] < lo_hi[1]):
            msg = ("The 'vergence_code_range' parameter of AgentConfig must be (low, high) "
                   f"with low < high. Got {self.vergence_code_range!r}.")
            raise ValueError(msg)
        object.__setattr__(self, "vergence_code_range", lo_hi)
        n = self.n_pooled + k
        if self.nac.n_features != n:
            msg = (f"expected nac.n_features == {n} ({len(self.scale_names)} scales x "
                   f"n_subspaces + {k} vergence tuning curves), got {self.nac.n_features}")
            raise ValueError(msg)

    @classmethod
    def with_policy(cls, nac: NacConfig, **fields: Any) -> AgentConfig:
        """``AgentConfig(nac=nac, **fields)`` with ``nac.n_features`` set to match the scales
        and the GASSOM size (the one number both configs must agree on)."""
        gassom = fields.get("gassom", GassomConfig())
        wide = fields.get("wide_scale", cls.__dataclass_fields__["wide_scale"].default)
        n_scales = len(SCALE_NAMES) + (1 if wide else 0)
        n_code = fields.get("vergence_code", cls.__dataclass_fields__["vergence_code"].default)
        nac = dataclasses.replace(nac, n_features=n_scales * gassom.n_subspaces + n_code)
        return cls(nac=nac, **fields)

    def to_json(self) -> str:
        """Canonical JSON of all fields (stored in state files to detect mismatches)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> AgentConfig:
        """Inverse of :meth:`to_json`."""
        d = json.loads(text)
        d.setdefault("wide_scale", 0)  # files from before the option had the paper's scales
        # before the gain the wide scale learned at 1 (three-scale files: no wide scale, no gain)
        d.setdefault("wide_rate_gain", 1.0 if d["wide_scale"] else None)
        d.setdefault("scaler_per_scale", False)
        d.setdefault("vergence_code", 0)  # files from before the option: the paper's input
        # files from before the option lack the range; a few written while it was optional hold null
        d["vergence_code_range"] = tuple(d.get("vergence_code_range")
                                         or cls.__dataclass_fields__["vergence_code_range"].default)
        g = dict(d["gassom"])
        g["map_shape"] = tuple(g["map_shape"])
        nac = dict(d["nac"])
        nac.setdefault("greedy_average_share", 0.0)  # files from before the tail average
        return cls(gassom=GassomConfig(**g), nac=NacConfig(**nac),
                   **{k: v for k, v in d.items() if k not in ("gassom", "nac")})


class FrameResult(NamedTuple):
    """What the encoder makes of one stereo frame.

    pooled : (n_features,) float32 scaled features for the policy (Eq. 5-6, then the running
        z-score): 324 per scale, 1 296 with the wide scale, 972 without.
    errors : {"coarse", "medium", "fine"(, "wide")} -> E_s, mean reconstruction error per
        scale (Eq. 11).
    reward : -mean(E_s) (Eq. 10), rounded to float32 (its precision on the wire).
    raw : (n_features,) float32 pooled responses before scaling.
    """

    pooled: np.ndarray
    errors: dict[str, float]
    reward: float
    raw: np.ndarray


class PendingFrame(NamedTuple):
    """An encoded frame awaiting its GASSOM update (:meth:`AecEncoder.learn_frame`).

    coded : scale -> (patches (n, 200), their Encoding under the bases of the time).
    n_frames : the encoder's update counter when it was encoded (detects stale frames).
    """

    coded: dict[str, tuple[np.ndarray, Encoding]]
    n_frames: int


# Fields only the vergence policy reads: an encoder state is checked without them, so a run's
# encoder and policy files load together whatever the policy's input was.
POLICY_ONLY_FIELDS = ("nac", "vergence_code", "vergence_code_range")
# NacConfig fields that only choose the weights of greedy (test) actions: training is the same
# whatever they are, so a policy state loads under any of their values.
GREEDY_ONLY_NAC_FIELDS = ("greedy_average", "greedy_average_share")


def _differing(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of the fields whose values differ between two config dicts."""
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out += _differing(x, y, f"{prefix}{key}.")
        elif x != y:
            out.append(f"{prefix}{key} (saved {x!r}, here {y!r})")
    return out


def _check_config_json(state: dict[str, Any], cfg: AgentConfig, what: str) -> None:
    stored = state.get("config")
    if stored is None:
        raise StateFormatError(f"expected a {what} state with its config, got keys {sorted(state)}")
    try:  # through from_json: fields added since the file was written take their defaults
        saved = AgentConfig.from_json(str(np.asarray(stored)))
    except (TypeError, ValueError, KeyError) as exc:
        raise StateFormatError(f"the {what} state's config is not an AgentConfig: {exc}") from exc
    saved_d, cfg_d = json.loads(saved.to_json()), json.loads(cfg.to_json())
    if what == "encoder":
        for name in POLICY_ONLY_FIELDS:
            saved_d.pop(name), cfg_d.pop(name)
    else:
        for name in GREEDY_ONLY_NAC_FIELDS:
            saved_d["nac"].pop(name, None), cfg_d["nac"].pop(name, None)
    if saved_d != cfg_d:
        msg = (f"the {what} state was saved with another configuration: "
               + "; ".join(_differing(saved_d, cfg_d)))
        raise StateFormatError(msg)


class AecEncoder:
    """Patches, one GASSOM per scale (coarse, medium, fine, wide), running feature scaler and
    the reward.

    Parameters
    ----------
    config : AgentConfig
    rng : np.random.Generator for the initial bases.
    """

    def __init__(self, config: AgentConfig, rng: np.random.Generator) -> None:
        self.config = config
        # the paper's scales draw the same bases with and without the wide scale
        seeds = rng.spawn(len(SCALE_NAMES)) + (rng.spawn(1) if config.wide_scale else [])
        self.gassoms: dict[str, Gassom] = {
            name: Gassom(config.wide_gassom if name == "wide" else config.gassom, r)
            for name, r in zip(config.scale_names, seeds)
        }
        self._wide = wide_scale_spec(config.wide_scale) if config.wide_scale else None
        self.scaler = RunningScaler(
            config.n_pooled, config.scaling, rate=config.scaler_rate,
            clip=config.scaler_clip, cap=config.scaler_cap,
            blocks=len(config.scale_names) if config.scaler_per_scale else 1,
        )
        self.n_frames_ = 0

    @property
    def coarse_bases(self) -> np.ndarray:
        """(N, 200, 2) bases of the coarse scale (the saliency response maps use them)."""
        return self.gassoms["coarse"].bases_

    def encode(self, left: np.ndarray, right: np.ndarray) -> dict[str, tuple[np.ndarray, Encoding]]:
        """Patches and their encoding per scale, without learning."""
        patches = vergence_patches(left, right)
        if self._wide is not None:
            patches["wide"] = scale_patches(left, right, self._wide)
        return {name: (x, self.gassoms[name].encode(x)) for name, x in patches.items()}

    def encode_frame(
        self, left: np.ndarray, right: np.ndarray, *, learn: bool = True
    ) -> tuple[FrameResult, PendingFrame]:
        """Features, errors and reward of one frame from the current bases (no GASSOM update).

        Split from :meth:`learn_frame` so a node can publish the result before the expensive
        basis update, letting the policy and the head work on this frame meanwhile.

        Parameters
        ----------
        left, right : (H, W) greyscale eye images, fixation at the centre.
        learn : fold the pooled responses into the running feature scaler first (the features
            are scaled with statistics that include this frame, as :meth:`observe` always did);
            False for evaluation: no state changes. After ``config.scaler_freeze_after``
            learned frames the scaler no longer learns.

        Returns
        -------
        result : FrameResult for the policy.
        pending : what :meth:`learn_frame` needs to update the bases from this frame.
        """
        coded = self.encode(left, right)
        errors = {name: float(enc.errors.mean()) for name, (_, enc) in coded.items()}
        raw = np.concatenate([enc.responses.mean(axis=0) for _, enc in coded.values()])
        freeze = self.config.scaler_freeze_after
        pooled = self.scaler(raw, learn=learn and not (freeze and self.n_frames_ >= freeze))
        counted = [e for name, e in errors.items()
                   if name != "wide" or self.config.wide_in_reward]
        # float32: the precision the reward has on the wire (/aec/reward, 32FC1), so the ROS
        # graph's policy and the in-process driver's learn from the same number
        reward = float(np.float32(-np.mean(counted)))
        result = FrameResult(pooled, errors, reward, raw.astype(np.float32))
        return result, PendingFrame(coded, self.n_frames_)

    def learn_frame(self, pending: PendingFrame, *, new_fixation: bool = False) -> None:
        """GASSOM update from a frame of :meth:`encode_frame` (Eq. 3-4).

        Parameters
        ----------
        pending : the second output of the latest :meth:`encode_frame`; a pending frame from
            before another update is rejected (its encodings no longer match the bases).
        new_fixation : the frame starts a fixation (after a saccade or a scene change), so the
            GASSOM's slowness filter restarts.
        """
        if pending.n_frames != self.n_frames_:
            msg = (f"expected the pending frame of update {self.n_frames_}, got one of update "
                   f"{pending.n_frames} (learn each encoded frame once, in order)")
            raise ValueError(msg)
        for name, (x, enc) in pending.coded.items():
            g = self.gassoms[name]
            if new_fixation:
                g.reset_sequence()
            g.partial_fit(x, enc)
        self.n_frames_ += 1

    def observe(
        self,
        left: np.ndarray,
        right: np.ndarray,
        *,
        learn: bool = True,
        new_fixation: bool = False,
    ) -> FrameResult:
        """Encode one frame; with ``learn`` also update the bases and the feature scaler.

        :meth:`encode_frame` then (with ``learn``) :meth:`learn_frame`: the reward and features
        come from the bases before this frame's update.

        Parameters
        ----------
        left, right : (H, W) greyscale eye images, fixation at the centre.
        learn : False for evaluation: no state changes at all.
        new_fixation : the frame starts a fixation (after a saccade or a scene change), so the
            GASSOM's slowness filter restarts.
        """
        result, pending = self.encode_frame(left, right, learn=learn)
        if learn:
            self.learn_frame(pending, new_fixation=new_fixation)
        return result

    def state_dict(self) -> dict[str, Any]:
        """Bases, filter beliefs and counters of the three GASSOMs, scaler, config."""
        return {
            "config": np.array(self.config.to_json()),
            "n_frames": np.int64(self.n_frames_),
            "scaler": self.scaler.state_dict(),
            **{name: g.state_dict() for name, g in self.gassoms.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> AecEncoder:
        """Restore :meth:`state_dict` output; rejects a state of another configuration."""
        _check_config_json(state, self.config, "encoder")
        for name, g in self.gassoms.items():
            g.load_state_dict(state[name])
        self.scaler.load_state_dict(state["scaler"])
        self.n_frames_ = int(state["n_frames"])
        return self


class VergencePolicy:
    """Natural actor-critic plus the bookkeeping of "learn only within a fixation".

    Parameters
    ----------
    config : AgentConfig
    rng : np.random.Generator for the initial weights and action sampling.
    """

    def __init__(self, config: AgentConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.nac = NaturalActorCritic(config.nac, rng)
        self.prev_features_: np.ndarray | None = None
        self.prev_action_: int | None = None
        self.prev_reward_: float | None = None
        self.last_td_error_: float | None = None

    def step(
        self,
        features: np.ndarray,
        reward: float,
        new_fixation: bool,
        greedy: bool = False,
        *,
        learn: bool = True,
        vergence: float | None = None,
    ) -> tuple[int, np.ndarray]:
        """Learn from the transition that led here (if within a fixation), then act.

        Parameters
        ----------
        features : (n_features,) scaled features of the current frame (the pooled responses;
            with ``config.vergence_code`` the code of ``vergence`` is appended here).
        reward : reward of the current frame (the outcome of the previous action).
        new_fixation : the current frame follows a saccade: the previous action did not lead
            here, so no update.
        greedy : argmax action instead of sampling.
        learn : False for evaluation: no weights, counters or memory change (sampling, if not
            greedy, still draws from the policy's generator).
        vergence : the current vergence in rig units (the eyes' motor state at this frame);
            required with ``config.vergence_code``, ignored without.

        Returns
        -------
        action : index into the rig's ``vergence_actions``.
        probabilities : (n_actions,) the policy's distribution at this frame.
        """
        features = self.policy_input(features, vergence)
        if not learn:
            return self.nac.act(features, greedy=greedy)
        if not new_fixation and self.prev_features_ is not None:
            decrease = self.config.reward == "error_decrease"
            learned = reward - self.prev_reward_ if decrease else reward
            self.last_td_error_ = self.nac.update(
                self.prev_features_, self.prev_action_, learned, features
            )
        action, p = self.nac.act(features, greedy=greedy)
        self.prev_features_ = np.array(features, dtype=np.float32)
        self.prev_action_ = action
        self.prev_reward_ = float(reward)
        return action, p

    def policy_input(self, features: np.ndarray, vergence: float | None) -> np.ndarray:
        """The NAC's input: the scaled features, and the vergence code if configured."""
        k = self.config.vergence_code
        if not k:
            return features
        if vergence is None:
            raise ValueError("expected the current vergence: this policy's input includes a "
                             f"vergence code (AgentConfig.vergence_code={k})")
        code = vergence_code(vergence, k, *self.config.vergence_code_range)
        return np.concatenate([np.asarray(features, dtype=np.float64).ravel(), code])

    def state_dict(self) -> dict[str, Any]:
        """NAC weights, RNG, counters and the pending transition."""
        state: dict[str, Any] = {"config": np.array(self.config.to_json()),
                                 "nac": self.nac.state_dict()}
        if self.prev_features_ is not None:
            state["prev_features"] = self.prev_features_.copy()
            state["prev_action"] = np.int64(self.prev_action_)
            state["prev_reward"] = np.float64(self.prev_reward_)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> VergencePolicy:
        """Restore :meth:`state_dict` output; rejects a state of another configuration."""
        _check_config_json(state, self.config, "policy")
        self.nac.load_state_dict(state["nac"])
        if "prev_features" in state:
            self.prev_features_ = np.asarray(state["prev_features"], dtype=np.float32).copy()
            self.prev_action_ = int(state["prev_action"])
            # files from before the reward option: the pending reward's frame was not kept
            self.prev_reward_ = float(state.get("prev_reward", np.nan))
        else:
            self.prev_features_ = None
            self.prev_action_ = None
            self.prev_reward_ = None
        return self


class AecAgent:
    """Encoder + vergence policy in one process (the in-process driver's agent).

    Parameters
    ----------
    config : AgentConfig (default: the paper's values, and docs/deviations.md where it gives none).
    seed : seeds independent generators for the encoder and the policy.
    """

    def __init__(self, config: AgentConfig | None = None, seed: int = 0) -> None:
        self.config = config or AgentConfig()
        root = np.random.default_rng(seed)
        enc_rng, pol_rng = root.spawn(2)
        self.encoder = AecEncoder(self.config, enc_rng)
        self.policy = VergencePolicy(self.config, pol_rng)

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> AecAgent:
        """An agent with the configuration saved in ``state`` (the policy part's, which holds
        every field, else the encoder's; the defaults if neither holds one) and that state
        loaded, generators included."""
        stored = state.get("policy", {}).get("config")
        if stored is None:
            stored = state.get("encoder", {}).get("config")
        if stored is None:
            return cls().load_state_dict(state)
        return cls(AgentConfig.from_json(str(np.asarray(stored)))).load_state_dict(state)

    def observe(self, left: np.ndarray, right: np.ndarray, *, learn: bool = True,
                new_fixation: bool = False) -> FrameResult:
        """:meth:`AecEncoder.observe`."""
        return self.encoder.observe(left, right, learn=learn, new_fixation=new_fixation)

    def vergence_step(self, result: FrameResult, new_fixation: bool, greedy: bool = False, *,
                      learn: bool = True, vergence: float | None = None) -> tuple[int, np.ndarray]:
        """:meth:`VergencePolicy.step` on an encoder result: (action index, probabilities)."""
        return self.policy.step(result.pooled, result.reward, new_fixation, greedy, learn=learn,
                                vergence=vergence)

    def step(self, left: np.ndarray, right: np.ndarray, *, new_fixation: bool,
             learn: bool = True, greedy: bool = False,
             vergence: float | None = None) -> tuple[int, FrameResult]:
        """One frame: encode (and learn), then choose the vergence action index
        (``vergence``: the rig's current vergence, for a policy with a vergence code)."""
        res = self.observe(left, right, learn=learn, new_fixation=new_fixation)
        return self.vergence_step(res, new_fixation, greedy, learn=learn, vergence=vergence)[0], res

    def state_dict(self) -> dict[str, Any]:
        """Both parts, as saved by :func:`aec_nodes.state.save_state`."""
        return {"encoder": self.encoder.state_dict(), "policy": self.policy.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> AecAgent:
        """Restore both parts, or just the one present (partial files)."""
        if "encoder" not in state and "policy" not in state:
            raise StateFormatError(f"expected 'encoder' and/or 'policy' parts, got {sorted(state)}")
        if "encoder" in state:
            self.encoder.load_state_dict(state["encoder"])
        if "policy" in state:
            self.policy.load_state_dict(state["policy"])
        return self


def vergence_kwargs(agent: Any, rig: Any) -> dict[str, float]:
    """``{"vergence": rig.vergence()}`` for an agent whose policy reads a vergence code
    (``AgentConfig.vergence_code``), else ``{}``: the keywords a driver passes to
    :meth:`AecAgent.step` / :meth:`AecAgent.vergence_step` each frame."""
    if getattr(getattr(agent, "config", None), "vergence_code", 0):
        return {"vergence": float(rig.vergence())}
    return {}
