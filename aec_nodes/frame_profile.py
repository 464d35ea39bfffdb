"""Where a training frame's CPU goes: per-stage times of :meth:`Trainer.frame_step` on a rig.

:func:`profile_frames` drives a :class:`aec_nodes.training.Trainer` frame by frame and times the
real calls the driver makes by wrapping them on the instances it built (and, for the patch
extraction, on the name :mod:`aec_nodes.agent` calls, restored afterwards). The wrappers only
read a clock around each call, so the run computes the same numbers as an unwrapped one.

Stages (``STAGES``):

- ``render``: ``rig.render()`` (both eyes);
- ``patches``: ``vergence_patches`` and the wide scale's ``scale_patches``;
- ``encode``: ``Gassom.encode`` of every scale;
- ``gassom_update``: ``Gassom.partial_fit`` of every scale;
- ``nac``: ``VergencePolicy.step`` (vergence code, NAC update and action);
- ``saliency``: ``SaccadeChooser.plan`` (response maps, saliency map, reachable pixels,
  target, gaze);
- ``bookkeeping``: the rest of ``frame_step`` (scaler, reward, rig moves, scene changes).

Each stage's figure is the median over fixations of its time per frame within the fixation,
so the once-per-fixation saliency is amortised over the fixation's frames.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

__all__ = ["STAGES", "FrameProfile", "make_head_trainer", "profile_frames", "throughput"]

STAGES = ("render", "patches", "encode", "gassom_update", "nac", "saliency", "bookkeeping")


class FrameProfile(dict):
    """``{stage: ms per frame (median over fixations)}`` plus ``cpu_ms_per_frame``,
    ``wall_ms_per_frame`` and ``frames_per_s``; ``shares()`` gives each stage's share."""

    def shares(self) -> dict[str, float]:
        """Each stage's median over the sum of the stage medians."""
        total = sum(self[s] for s in STAGES)
        return {s: self[s] / total for s in STAGES}


def make_head_trainer(seed: int = 0, saccades: str = "lbaim", threads: int | None = None) -> Any:
    """The in-process driver as ``aec_nodes.inprocess_run`` builds it on the head rig (no
    recorder, no evaluation rig): a :class:`Trainer` with the default agent, or with
    ``threads`` an :class:`aec_nodes.pipelined.PipelinedTrainer` of that many threads."""
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig, default_agent

    rig = make_rig("head", seed=seed)
    chooser = SaccadeChooser.for_seed(saccades, seed, rig=rig)
    cfg = TrainingConfig(frames=10**9, progress_every=0)
    kwargs: dict[str, Any] = {}
    if threads is not None:
        from aec_nodes.pipelined import PipelinedTrainer as Trainer

        kwargs["threads"] = threads
    return Trainer(rig, default_agent(seed=seed), cfg, saccades=chooser, seed=seed, log=None,
                   **kwargs)


def throughput(trainer: Any, n_frames: int = 1000, warmup: int = 100) -> dict[str, float]:
    """Wall-clock ``frames_per_s`` and process ``cpu_ms_per_frame`` of ``n_frames`` frames of
    ``trainer`` after ``warmup`` (no wrappers; a pipelined trainer's last update included)."""
    for _ in range(warmup):
        trainer.frame_step()
    wait = getattr(trainer, "wait_learning", lambda: None)
    wait()
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(n_frames):
        trainer.frame_step()
    wait()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"frames_per_s": n_frames / wall, "cpu_ms_per_frame": cpu * 1e3 / n_frames}


class _Clock:
    def __init__(self) -> None:
        self.acc = dict.fromkeys(STAGES, 0.0)

    def wrap(self, stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        acc = self.acc
        clock = time.perf_counter

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[stage] += clock() - t0

        return timed


@contextmanager
def _patched(obj: Any, name: str, value: Any) -> Iterator[None]:
    had = name in vars(obj)
    old = vars(obj)[name] if had else None
    setattr(obj, name, value)
    try:
        yield
    finally:
        if had:
            setattr(obj, name, old)
        else:
            delattr(obj, name)


def profile_frames(trainer: Any, n_frames: int = 1000, warmup: int = 100) -> FrameProfile:
    """Run ``warmup + n_frames`` frames of ``trainer`` and time its stages.

    Parameters
    ----------
    trainer : an :class:`aec_nodes.training.Trainer` (e.g. :func:`make_head_trainer`); it is
        advanced by that many frames.
    n_frames : measured frames (rounded down to whole fixations).
    warmup : frames run first and not measured (first-call allocations, caches).

    Returns
    -------
    FrameProfile : ms per frame for every stage in ``STAGES``, ``cpu_ms_per_frame`` (process
        CPU time, median over fixations), ``wall_ms_per_frame`` and ``frames_per_s`` (all
        measured frames).
    """
    import aec_nodes.agent as agent_mod

    clock = _Clock()
    agent, rig = trainer.agent, trainer.rig
    enc = agent.encoder
    fpf = trainer.config.frames_per_fixation
    for _ in range(warmup):
        trainer.frame_step()
    # align the measured blocks with fixations
    while trainer.frame_ % fpf:
        trainer.frame_step()
    patches = [(agent_mod, "vergence_patches"), (agent_mod, "scale_patches")]
    instance = [(rig, "render", "render"), (agent.policy, "step", "nac"),
                (trainer.saccades, "plan", "saliency")]
    instance += [(g, "encode", "encode") for g in enc.gassoms.values()]
    instance += [(g, "partial_fit", "gassom_update") for g in enc.gassoms.values()]
    n_blocks = max(n_frames // fpf, 1)
    per_block = {s: np.empty(n_blocks) for s in (*STAGES, "total", "cpu")}
    stack = []
    try:
        for mod, name in patches:
            cm = _patched(mod, name, clock.wrap("patches", getattr(mod, name)))
            cm.__enter__()
            stack.append(cm)
        for obj, name, stage in instance:
            cm = _patched(obj, name, clock.wrap(stage, getattr(obj, name)))
            cm.__enter__()
            stack.append(cm)
        wall0 = time.perf_counter()
        for b in range(n_blocks):
            for s in STAGES:
                clock.acc[s] = 0.0
            c0, t0 = time.process_time(), time.perf_counter()
            for _ in range(fpf):
                trainer.frame_step()
            total = time.perf_counter() - t0
            per_block["cpu"][b] = time.process_time() - c0
            per_block["total"][b] = total
            clock.acc["bookkeeping"] = total - sum(clock.acc[s] for s in STAGES[:-1])
            for s in STAGES:
                per_block[s][b] = clock.acc[s]
        wall = time.perf_counter() - wall0
    finally:
        for cm in reversed(stack):
            cm.__exit__(None, None, None)
    scale = 1e3 / fpf
    out = FrameProfile({s: float(np.median(per_block[s]) * scale) for s in STAGES})
    out["cpu_ms_per_frame"] = float(np.median(per_block["cpu"]) * scale)
    out["wall_ms_per_frame"] = wall * 1e3 / (n_blocks * fpf)
    out["frames_per_s"] = n_blocks * fpf / wall
    return out
