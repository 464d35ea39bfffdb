"""The in-process driver on two cores: frame k's GASSOM update runs while frame k+1 renders.

A frame's action needs the features of the bases *before* its update
(:meth:`aec_nodes.agent.AecEncoder.encode_frame`), and the update of frame k
(:meth:`~aec_nodes.agent.AecEncoder.learn_frame`, about a third of a frame's CPU) is needed
only by the encoding of frame k+1. So :class:`PipelinedTrainer` acts on frame k, moves the
eyes, hands the update to a worker thread and renders frame k+1 meanwhile (OpenCV's warp,
the renderer's compiled merge, the GASSOM's compiled loops and BLAS all release the GIL); it
waits for the update before encoding frame k+1 (and before choosing a saccade, which reads
the coarse bases of that frame) and before a test. Every number is computed from the same inputs in the same
order as :meth:`Trainer.frame_step`, so a run is bit-identical to the serial one
(tests/test_frame_speed.py); ``threads=1`` is the serial driver itself.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

from aec_nodes.agent import vergence_kwargs
from aec_nodes.training import Checkpoint, FrameRecord, Trainer

__all__ = ["PipelinedTrainer"]


@dataclass
class PipelinedTrainer(Trainer):
    """:class:`Trainer` with each frame's GASSOM update overlapped with the next render.

    Parameters
    ----------
    threads : 2 (the update on a worker thread) or 1 (exactly :meth:`Trainer.frame_step`;
        for a sweep that already runs one job per core).
    Other parameters as :class:`Trainer`.

    Notes
    -----
    After :meth:`frame_step` the agent's bases may still be updating: call
    :meth:`wait_learning` before reading the encoder's state (:meth:`evaluate` and
    :meth:`run` do).
    """

    threads: int = 2
    _pool: ThreadPoolExecutor | None = field(default=None, init=False, repr=False)
    _learning: Future | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.threads not in (1, 2):
            raise ValueError(f"The 'threads' parameter of PipelinedTrainer must be 1 or 2. Got {self.threads!r}.")
        super().__post_init__()

    def wait_learning(self) -> None:
        """Block until the last frame's GASSOM update is applied (re-raises its error)."""
        pending, self._learning = self._learning, None
        if pending is not None:
            pending.result()

    def close(self) -> None:
        """Apply the pending update and stop the worker thread."""
        self.wait_learning()
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def frame_step(self) -> FrameRecord:
        """:meth:`Trainer.frame_step`, the GASSOM update left running on the worker."""
        if self.threads == 1:
            return super().frame_step()
        new_fixation = self.begin_frame()
        left, right = self.rig.render()  # alongside the previous frame's update
        self.wait_learning()
        plan = self.plan_saccade(left, right)
        agent = self.agent
        # AecAgent.step: encode_frame, learn_frame, then the policy on the frame's result;
        # the policy never reads the bases, so the update may come after it
        res, pending = agent.encoder.encode_frame(left, right, learn=True)
        action = agent.vergence_step(res, new_fixation, **vergence_kwargs(agent, self.rig))[0]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="gassom-update")
        self._learning = self._pool.submit(agent.encoder.learn_frame, pending,
                                           new_fixation=new_fixation)
        return self._act(action, res.reward, new_fixation, plan)

    def evaluate(self, max_conditions: int | None) -> Checkpoint:
        """:meth:`Trainer.evaluate` with the bases up to date."""
        self.wait_learning()
        return super().evaluate(max_conditions)
