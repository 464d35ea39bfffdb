"""One pass over a recorded bag -> per-frame arrays (:class:`Streams`), without rclpy.

Only per-frame scalars and per-map summaries are kept, never all images, so a 300k-frame run fits
in memory. Frames are named by the messages' header stamps (the nearest frame of the grid).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aec_nodes.bagio import BagError, BagReader
from aec_nodes.evaluation.config import EvalConfig, EvaluationError
from aec_nodes.evaluation.metrics import disparity_difference, vergence_demand
from aec_wire import topics
from aec_wire.messages import FRAME_PERIOD_NS, MessageFormatError, image_to_array, stamp_to_ns
from sim_head.kinematics import JOINT_NAMES, dofs_from_joint_state, eye_yaws
from sim_head.textures import window_entropy

__all__ = ["TOPICS", "Streams", "decode_image", "read_streams", "stamp_frame"]

# The names a graph in the root namespace records (``/head/...``, ``/aec/...``).
T_LEFT, T_RIGHT, T_JOINTS, T_TRUTH, T_REWARD, T_FIXATION, T_SALIENCY, T_DEPTH, T_INFO, T_SCENE = (
    topics.resolve(name) for name in (
        topics.image_raw("left"), topics.image_raw("right"), topics.JOINT_STATES,
        topics.GROUND_TRUTH_JOINT_STATES, topics.REWARD, topics.FIXATION, topics.SALIENCY_MAP,
        topics.depth("left"), topics.camera_info("left"), topics.SCENE)
)  # fmt: skip
VERSION, VERGENCE = JOINT_NAMES[1:]
TOPICS = (T_LEFT, T_RIGHT, T_JOINTS, T_TRUTH, T_REWARD, T_FIXATION, T_SALIENCY, T_DEPTH, T_INFO,
          T_SCENE)  # fmt: skip


def stamp_frame(stamp: Any, period_ns: int = FRAME_PERIOD_NS) -> int:
    """Frame index of a decoded ``builtin_interfaces/Time``: the nearest frame of the grid.

    Unlike :func:`aec_wire.messages.stamp_to_frame`, a stamp off the grid is rounded, not
    rejected, so a bag can be read with another ``frame_period_ns`` than it was recorded with.
    """
    return int(round(stamp_to_ns(stamp) / period_ns))


def decode_image(msg: Any) -> np.ndarray:
    """A decoded (rosbags) ``sensor_msgs/Image`` as a (height, width) view: mono8 -> uint8,
    32FC1 -> float32 (:func:`aec_wire.messages.image_to_array`).

    Raises
    ------
    EvaluationError
        For another encoding, an empty image or a buffer that does not match height x step.
    """
    try:
        return image_to_array(msg)
    except MessageFormatError as err:
        raise EvaluationError(str(err)) from err


def _dofs(msg: Any) -> dict[str, float]:
    """The degrees of freedom a decoded JointState gives (the URDF's joints, or the names of
    bags recorded before the head published them: :func:`sim_head.kinematics.dofs_from_joint_state`);
    {} for a message whose names and positions do not pair up."""
    try:
        return dofs_from_joint_state(list(msg.name), list(msg.position))
    except ValueError:
        return {}


@dataclass
class Streams:
    """What one pass over a bag keeps: per-frame scalars and per-saliency-map summaries.

    Attributes (frames are frame indices from the header stamps; arrays sorted by frame)
    -------------------------------------------------------------------------------------
    reward_frames (n,) int64, e_avg (n,) float32 (-reward), scale_errors (n, 3) float32.
    verg_frames (m,) int64, vergence_error (m,) float64 rad (current - ideal).
    fixation_frames (f,) int64: the frame each ``/aec/fixation`` was stamped with (last frame of
        the fixation that ends); fixation_targets (f, 2) float64 (row, col); fixation_index (f,).
    entropy_frames (e,) int64, entropy (e,) float64: Eq. 22 of both eyes' central windows, averaged.
    dd_frames (p,) int64, dd_policy (p,), dd_random (p,): Eq. 25 terms per saliency map (Fig. 11).
    scenes: [(frame, frame_id)] of ``/head/scene``.
    last_saliency: (frame, map) of the last recorded saliency map, for the report's picture.
    last_pair: (frame, left, right) of the last recorded eye pair, for the report's anaglyph.
    topics: message count per topic present in the bag.
    """

    reward_frames: np.ndarray
    e_avg: np.ndarray
    scale_errors: np.ndarray
    verg_frames: np.ndarray
    vergence_error: np.ndarray
    fixation_frames: np.ndarray
    fixation_targets: np.ndarray
    fixation_index: np.ndarray
    entropy_frames: np.ndarray
    entropy: np.ndarray
    dd_frames: np.ndarray
    dd_policy: np.ndarray
    dd_random: np.ndarray
    scenes: list[tuple[int, str]]
    last_saliency: tuple[int, np.ndarray] | None
    last_pair: tuple[int, np.ndarray, np.ndarray] | None
    topics: dict[str, int]


def read_streams(path: Path | str, cfg: EvalConfig | None = None) -> Streams:
    """One pass over a bag: the per-frame scalars and per-map summaries of every figure.

    Raises
    ------
    EvaluationError
        The bag cannot be read, or holds none of the evaluation topics.
    """
    cfg = cfg or EvalConfig()
    period = cfg.frame_period_ns
    reward: dict[int, np.ndarray] = {}
    current: dict[int, float] = {}
    ideal: dict[int, float] = {}
    yaw: dict[int, float] = {}
    fixations: dict[int, tuple[float, float, int]] = {}
    halves: dict[int, dict[str, Any]] = {}
    entropy: dict[int, float] = {}
    pending: dict[int, dict[str, Any]] = {}
    dd: dict[int, tuple[float, float]] = {}
    scenes: list[tuple[int, str]] = []
    last_saliency = None
    last_pair = None
    K: np.ndarray | None = None
    counts: dict[str, int] = {}

    def complete_fig11(frame: int) -> None:
        entry = pending[frame]
        if "saliency" not in entry or "depth" not in entry or K is None:
            return
        del pending[frame]
        sal, depth = entry["saliency"], entry["depth"]
        demand = vergence_demand(depth, K, cfg.baseline_m, yaw.get(frame, 0.0))
        centre = (sal.shape[0] // 2, sal.shape[1] // 2)
        dd[frame] = disparity_difference(sal, demand, centre)
        for old in [k for k in pending if k < frame - 50]:
            del pending[old]  # its partner never came (e.g. depth decimated)

    try:
        with BagReader(path) as reader:
            present = {t.name for t in reader.topics}
            wanted = [t for t in TOPICS if t in present]
            if T_REWARD not in present:
                msg = f"{path}: no {T_REWARD} topic, not a recording of the aec graph (topics: {sorted(present)})"
                raise EvaluationError(msg)
            for message, msg in reader.decoded(wanted):
                topic = message.topic
                counts[topic] = counts.get(topic, 0) + 1
                if topic == T_SCENE:
                    scenes.append((stamp_frame(msg.stamp, period), str(msg.frame_id)))
                    continue
                if topic == T_INFO:
                    if K is None:
                        K = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
                    continue
                frame = stamp_frame(msg.header.stamp, period)
                if topic == T_REWARD:
                    row = decode_image(msg).ravel()
                    if row.size >= 4:
                        reward[frame] = row[:4].astype(np.float32)
                elif topic == T_JOINTS:
                    dofs = _dofs(msg)
                    if VERGENCE in dofs:
                        current[frame] = dofs[VERGENCE]
                        if VERSION in dofs:
                            yaw[frame] = eye_yaws(dofs[VERSION], dofs[VERGENCE])[0]
                elif topic == T_TRUTH:
                    dofs = _dofs(msg)
                    if VERGENCE in dofs:
                        ideal[frame] = dofs[VERGENCE]
                elif topic == T_FIXATION:
                    p = msg.point
                    fixations[frame] = (float(p.y), float(p.x), int(round(p.z)))
                elif topic in (T_LEFT, T_RIGHT):
                    side = "left" if topic == T_LEFT else "right"
                    entry = halves.setdefault(frame, {})
                    entry[side] = decode_image(msg)
                    if len(entry) == 2:
                        del halves[frame]
                        left, right = entry["left"], entry["right"]
                        if min(left.shape) >= cfg.entropy_window:
                            entropy[frame] = 0.5 * (
                                window_entropy(left, cfg.entropy_window)
                                + window_entropy(right, cfg.entropy_window)
                            )
                        last_pair = (frame, left.copy(), right.copy())
                        for old in [k for k in halves if k < frame]:
                            del halves[old]
                elif topic == T_SALIENCY:
                    sal = decode_image(msg)
                    last_saliency = (frame, sal.copy())
                    pending.setdefault(frame, {})["saliency"] = sal.copy()
                    complete_fig11(frame)
                elif topic == T_DEPTH:
                    pending.setdefault(frame, {})["depth"] = decode_image(msg).copy()
                    complete_fig11(frame)
    except BagError as err:
        raise EvaluationError(str(err)) from err

    rf = np.array(sorted(reward), dtype=np.int64)
    rows = np.array([reward[f] for f in rf], dtype=np.float32).reshape(-1, 4)
    vf = np.array(sorted(set(current) & set(ideal)), dtype=np.int64)
    ff = np.array(sorted(fixations), dtype=np.int64)
    ef = np.array(sorted(entropy), dtype=np.int64)
    df = np.array(sorted(dd), dtype=np.int64)
    return Streams(
        reward_frames=rf,
        e_avg=-rows[:, 0],
        scale_errors=rows[:, 1:4],
        verg_frames=vf,
        vergence_error=np.array([current[f] - ideal[f] for f in vf], dtype=np.float64),
        fixation_frames=ff,
        fixation_targets=np.array([fixations[f][:2] for f in ff], dtype=np.float64).reshape(-1, 2),
        fixation_index=np.array([fixations[f][2] for f in ff], dtype=np.int64),
        entropy_frames=ef,
        entropy=np.array([entropy[f] for f in ef], dtype=np.float64),
        dd_frames=df,
        dd_policy=np.array([dd[f][0] for f in df], dtype=np.float64),
        dd_random=np.array([dd[f][1] for f in df], dtype=np.float64),
        scenes=scenes,
        last_saliency=last_saliency,
        last_pair=last_pair,
        topics=counts,
    )
