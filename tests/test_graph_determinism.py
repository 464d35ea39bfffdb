"""A lock-step run is the same run whatever the timing, and no other graph of the machine joins it.

The main job's seed 0 once diverged from its repeat at frame 11 612 (docs/results.md, "A graph
run that was not repeated"): its bag holds a scene change off the schedule, at frame 11 612, a
second ``robot_description`` and a test's topic (``/late/topic``): a test session had drawn the
same random ROS_DOMAIN_ID, and its service call to ``/head/randomize_scene`` reached the run's
head too. The tests below: domains are claimed, so a main job never takes one that a test
session (or another run) holds; and a run whose answers are held up long enough for the head to
re-send frames (a node frozen, as on a loaded machine) records what an undisturbed run records,
bit for bit.
"""

from __future__ import annotations

import importlib.util
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT, GraphRun, children

from aec_nodes.tools import ros_domain

FREEZE_S = 1.6  # longer than GraphRun's stall_timeout (1 s): the head re-sends the frame
FRAMES = 200


def _hold_in_child(domains: list[int], lock_dir: Path) -> subprocess.Popen:
    """A process that holds ``domains`` (as a test session or another main job would) until
    killed."""
    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from aec_nodes.tools.ros_domain import hold_domain\n"
        "ok = [hold_domain(int(d), lock_dir=Path(sys.argv[1])) for d in sys.argv[2:]]\n"
        "print('held' if all(ok) else 'busy', flush=True)\n"
        "time.sleep(600)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", code, str(lock_dir), *map(str, domains)],
                             stdout=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    assert child.stdout is not None
    try:
        answer = child.stdout.readline().strip()
    except BaseException:
        child.kill()
        child.wait()
        raise
    if answer != "held":  # not returned to the caller: end it here, or it sleeps holding locks
        child.kill()
        child.wait()
    assert answer == "held", f"the child could not hold {domains}: {answer!r}"
    return child


def test_the_main_job_never_takes_a_domain_another_process_holds(tmp_path, monkeypatch) -> None:
    """Every id of the main job's range but one is held by another process: the main job gets
    that one (a random id, as before, was another's now and then)."""
    from aec_nodes.experiment import default_ros_env

    pid = 4242  # a main job whose pid-seeded random id would have been 173
    assert random.Random(pid).randint(120, 220) == 173
    free = 177
    monkeypatch.setattr(ros_domain, "LOCK_DIR", tmp_path)
    monkeypatch.setattr(os, "getpid", lambda: pid)
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    child = _hold_in_child([d for d in range(120, 221) if d != free], tmp_path)
    try:
        default_ros_env()
        assert os.environ["ROS_DOMAIN_ID"] == str(free)
        assert ros_domain.holds_domain(free)
    finally:
        child.kill()
        child.wait()
        ros_domain.release_domain(free)


def test_a_claimed_domain_is_free_again_once_its_process_ended(tmp_path) -> None:
    child = _hold_in_child([150], tmp_path)
    try:
        assert not ros_domain.hold_domain(150, lock_dir=tmp_path)
        with pytest.raises(RuntimeError, match="held by another process"):
            ros_domain.claim_domain(150, 150, lock_dir=tmp_path)
        assert ros_domain.claim_domain(150, 151, lock_dir=tmp_path) == 151
    finally:
        child.kill()
        child.wait()
    assert ros_domain.hold_domain(150, lock_dir=tmp_path)  # the kernel let the lock go
    for d in (150, 151):
        ros_domain.release_domain(d, lock_dir=tmp_path)
        assert not ros_domain.holds_domain(d, lock_dir=tmp_path)


def test_the_test_session_holds_its_domain(ros_domain_id) -> None:
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert ros_domain.holds_domain(ros_domain_id)


def _compare_bags():
    spec = importlib.util.spec_from_file_location("compare_bags", ROOT / "scripts" / "compare_bags.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(tmp: Path, freezes: dict[str, int]) -> GraphRun:
    """A run of ``FRAMES`` frames (processes); each node of ``freezes`` is stopped (SIGSTOP) for
    ``FREEZE_S`` once the head published the frame given for it."""
    from sensor_msgs.msg import JointState

    from aec_nodes.experiment import FrameMonitor

    tmp.mkdir()
    run = GraphRun(tmp, 0, *(f"{n}.checkpoint_every_frames={FRAMES}"
                             for n in ("encoder", "vergence_policy")))  # fmt: skip
    monitor = FrameMonitor("/head/joint_states", JointState)
    try:
        for node, frame in sorted(freezes.items(), key=lambda item: item[1]):
            deadline = time.monotonic() + 120
            while monitor.frame < frame:
                assert run.proc.poll() is None, run.output()
                assert time.monotonic() < deadline, f"frame {frame} never came:\n{run.output()}"
                monitor.spin_for(0.01)
            pids = [p for p in children(run.tag)
                    if f"{node}_node" in Path(f"/proc/{p}/cmdline").read_text(errors="replace")]
            assert len(pids) == 1, pids
            os.kill(pids[0], signal.SIGSTOP)
            try:
                monitor.spin_for(FREEZE_S)
            finally:
                os.kill(pids[0], signal.SIGCONT)
        run.wait_checkpoints(FRAMES, timeout=240)
    finally:
        monitor.close()
        code = run.stop()
    assert code == 0, run.output()
    return run


@pytest.mark.ros
@pytest.mark.slow
def test_frames_re_sent_after_stalls_leave_the_run_bit_for_bit_the_same(tmp_path, ros_domain_id) -> None:
    """The policy frozen mid-fixation, the scheduler frozen before a saccade with a scene change
    (frame 119: fixation 12 starts in a new scene, fixations_per_scene 4): the head stalls and
    re-sends those frames; every learner answers them again without learning twice, and the
    bags agree with an undisturbed run's on every frame of every topic."""
    plain = _run(tmp_path / "plain", {})
    frozen = _run(tmp_path / "frozen", {"vergence_policy": 55, "saccade_scheduler": 112})
    resent = [line for line in frozen.output().splitlines() if "re-publishing frame" in line]
    assert len(resent) >= 2, frozen.output()
    compare = _compare_bags()
    topics = tuple(compare.DEFAULT_TOPICS)
    a, b = compare.read_frames(plain.bag, topics), compare.read_frames(frozen.bag, topics)
    for side in (a, b):  # only the frames both runs recorded in full: not the last ones
        for by_frame in side.values():
            for f in [f for f in by_frame if f >= FRAMES - 1]:
                del by_frame[f]
    result = compare.compare(a, b)
    assert result["/aec/reward"][0] >= FRAMES - 10, result
    assert result["/head/scene"][0] >= FRAMES // 40 - 1, result
    assert {t: first for t, (_, first) in result.items() if first is not None} == {}, result
    # and no frame of one run missing in the other (a scene change only one of them made)
    one_sided = {t: (compare.one_sided(a, b, t), compare.one_sided(b, a, t)) for t in topics}
    assert {t: v for t, v in one_sided.items() if v != ([], [])} == {}
