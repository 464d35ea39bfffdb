"""Where does a graph run part from the in-process driver's run of the same seed?

``python scripts/compare_runners.py RUN_FOLDER [--frames N]`` reads the bag of a main-job run
(``bags/<run>/``: its ``summary.json`` names the saccade policy and the seed), trains the
in-process driver with the same policy and seed, and compares, frame by frame, the features the
encoder published (``/aec/vergence_features``) and the reward (``/aec/reward``) with the
driver's. It prints the frames that match and the first that does not, with the head's pose
in both runs there; if all match, it compares the driver's learned state with the run's
checkpoints of the last frame compared (``--frames`` a multiple of the run's checkpoint
interval), array for array.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from aec_nodes.agent import AecAgent, AgentConfig
from aec_nodes.rigs import make_rig
from aec_nodes.saccade_policy import SaccadeChooser
from aec_nodes.state import load_state
from aec_nodes.training import Trainer, TrainingConfig
from aec_wire import topics

FRAME_NS = 40_000_000


def _recorded(bag: Path) -> tuple[dict, dict, dict]:
    features, rewards, joints = {}, {}, {}
    wanted = {topics.resolve(topics.VERGENCE_FEATURES): features,
              topics.resolve(topics.REWARD): rewards, topics.resolve(topics.JOINT_STATES): joints}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            frame = round((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                          / FRAME_NS)
            if conn.topic == topics.resolve(topics.JOINT_STATES):
                joints[frame] = dict(zip(msg.name, np.round(msg.position, 6)))
            else:
                wanted[conn.topic][frame] = np.frombuffer(bytes(msg.data), np.float32)
    return features, rewards, joints


def _run_config(run: Path) -> AgentConfig:
    """The agent configuration the run's encoder saved (its first checkpoint), else the default."""
    first = sorted((run / "checkpoints").glob("encoder_*.npz"))
    if not first:
        return AgentConfig()
    return AgentConfig.from_json(str(np.asarray(load_state(first[0])["encoder"]["config"])))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="a main-job run folder (bags/<run>)")
    p.add_argument("--frames", type=int, default=200, help="frames to compare (from 0)")
    a = p.parse_args(argv)
    try:
        summary = json.loads((a.run / "summary.json").read_text())
        saccades, seed, env = summary["saccades"], int(summary["seed"]), summary["env"]
    except (OSError, KeyError, ValueError) as exc:
        p.error(f"expected a run folder with a summary.json, got {a.run} ({exc})")
    if a.frames < 1:
        p.error(f"expected --frames >= 1, got {a.frames}")
    features, rewards, joints = _recorded(a.run / "bag")
    rig = make_rig(env, seed=seed)
    agent = AecAgent(_run_config(a.run), seed=seed)
    chooser = SaccadeChooser.for_seed(saccades, seed, rig=rig)
    trainer = Trainer(rig, agent, TrainingConfig(frames=a.frames, progress_every=0),
                      saccades=chooser, seed=seed, log=None)
    encode = agent.encoder.encode_frame
    seen = {}

    def spy(left, right, learn=True):
        result, pending = encode(left, right, learn=learn)
        if learn:
            seen[trainer.frame_] = (result.pooled.copy(), result.reward, rig.pose)
        return result, pending

    agent.encoder.encode_frame = spy
    for _ in range(min(a.frames, max(features, default=-1) + 1)):
        frame = trainer.frame_
        trainer.frame_step()
        if frame not in features:
            print(f"frame {frame}: not in the bag", file=sys.stderr)
            return 1
        pooled, reward, pose = seen[frame]
        diff = float(np.abs(pooled - features[frame]).max())
        if diff > 0:
            print(f"identical: frames 0-{frame - 1}" if frame else "identical: none")
            print(f"first difference: frame {frame}, features up to {diff:.3g} apart; reward "
                  f"{reward!r} in-process, {float(rewards[frame][0])!r} in the graph")
            print(f"pose in-process: {pose}; in the graph: {joints.get(frame)}")
            return 0
    print(f"identical: all {trainer.frame_} frames compared")
    return _compare_checkpoint(a.run, trainer.frame_, agent.state_dict())


def _differences(graph: object, driver: object, path: str) -> list[str]:
    """Entries of the driver's state tree that the graph's checkpoint lacks or holds otherwise."""
    if isinstance(driver, dict):
        if not isinstance(graph, dict):
            return [path]
        return [d for key, value in driver.items()
                for d in (_differences(graph[key], value, f"{path}/{key}") if key in graph
                          else [f"{path}/{key} (missing)"])]
    a, b = np.asarray(graph), np.asarray(driver)
    same = a.dtype == b.dtype and a.shape == b.shape and np.array_equal(
        a, b, equal_nan=a.dtype.kind in "fc")
    return [] if same else [path]


def _compare_checkpoint(run: Path, frame: int, state: dict) -> int:
    """The driver's agent after ``frame`` frames against the run's checkpoints of that frame."""
    files = {"encoder": run / "checkpoints" / f"encoder_{frame:08d}.npz",
             "policy": run / "checkpoints" / f"vergence_policy_{frame:08d}.npz"}
    if not all(f.exists() for f in files.values()):
        print(f"no checkpoints of frame {frame} in the run to compare the learned state with")
        return 0
    diffs = [d for part, f in files.items()
             for d in _differences(load_state(f)[part], state[part], part)]
    if diffs:
        print(f"learned state at frame {frame}: differs in {', '.join(diffs)}")
        return 1
    print(f"learned state at frame {frame}: identical to the run's checkpoints, bit for bit")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
