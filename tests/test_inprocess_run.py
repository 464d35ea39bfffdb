"""The in-process run: its recording rig notes what the saccade did without touching training."""

import io
import json
import math

import numpy as np
import pytest

from aec_nodes.inprocess_run import InProcessSpec, RecordingRig, run


class _ScriptedRig:
    """A rig whose vergence error each saccade moves by a known step."""

    def __init__(self):
        self.error = 2.0
        self.steps = iter([5.0, -3.0])
        self.vergence_unit = "deg"
        img = np.zeros((240, 320), np.uint8)
        img[:, 160:] = 255  # the central 55 columns: 27 dark (133..159), 28 bright (160..187)
        self.image = img

    def vergence_error(self):
        return self.error

    def saccade_to_pixel(self, u, v):
        self.error += next(self.steps)

    def render(self):
        return self.image, self.image


def test_the_recording_rig_notes_the_change_a_saccade_made_and_the_first_view():
    inner = _ScriptedRig()
    rig = RecordingRig(inner)
    rig.saccade_to_pixel(0, 0)  # not recording: nothing noted
    rig.render()
    assert rig.starts == [] and inner.error == 7.0
    rig.recording = True
    rig.saccade_to_pixel(0, 0)  # 7 -> 4
    rig.render()
    rig.render()  # only the first view after a saccade counts
    p = np.array([27, 28]) / 55
    bits = float(-(p * np.log2(p)).sum())
    assert len(rig.starts) == 1
    difference, after, entropy = rig.starts[0]
    assert (difference, after) == (-3.0, 4.0)
    assert entropy == pytest.approx(bits, abs=1e-12)
    assert rig.vergence_unit == "deg"  # everything else is the rig's own


@pytest.mark.slow
def test_an_in_process_run_trains_exactly_like_the_driver(tmp_path):
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig

    spec = InProcessSpec("head", "lbaim", 2, 60, checkpoints=2, progress_every=0)
    log = io.StringIO()
    summary = run(spec, tmp_path / "r", log=log)
    rig = make_rig("head", seed=2)
    trainer = Trainer(rig, AecAgent(AgentConfig(), seed=2),
                      TrainingConfig(frames=60, n_checkpoints=2, eval_conditions=None,
                                     progress_every=0),
                      saccades=SaccadeChooser.for_seed("lbaim", 2, rig=rig),
                      seed=2, log=None, eval_rig=make_rig("head", seed=2))
    plain = {str(cp.frame): cp.rmse for cp in trainer.run()}
    assert summary["rmse_curve"] == plain
    # greedy test actions use the tail average (the default); the summary also scores the
    # policy as trained, on the same test
    from aec_nodes.vergence_eval import evaluate_vergence

    nac = trainer.agent.policy.nac
    assert nac.averaging and not np.array_equal(nac.theta_avg_, nac.theta_)
    with nac.current_weights():
        current = evaluate_vergence(trainer.agent, make_rig("head", seed=2),
                                    np.random.default_rng(trainer.config.eval_seed))
    assert summary["rmse_after_current_weights"] == current.rmse
    assert summary["rmse_after_current_weights"] != summary["rmse_after"]  # not the average's
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["rmse_curve"] == plain
    # every checkpoint's test, set-up by set-up, with the head's conditions
    from aec_nodes.vergence_eval import read_evaluations

    rows = read_evaluations(tmp_path / "r" / summary["evaluations"])
    names = rig.bank.names("test")
    for frame, rmse in plain.items():
        mine = [r for r in rows if r["frame"] == int(frame)]
        assert [r["setup"] for r in mine] == list(range(42 * len(names)))
        assert math.sqrt(sum(r["final_error"] ** 2 for r in mine) / len(mine)) == pytest.approx(
            rmse, rel=1e-12)
        assert {r["texture_name"] for r in mine} == set(names)
        # the checkpoint's line names the texture of its worst set-up
        worst = max(mine, key=lambda r: abs(r["final_error"]))
        line = next(x for x in log.getvalue().splitlines() if f"checkpoint {frame}:" in x)
        assert f"worst {worst['final_error']:+.2f} from " in line
        assert f"({worst['texture_name']}); snapshot" in line
        assert {(r["depth_m"], r["initial_vergence_deg"]) for r in mine} == {
            (str(d), str(v)) for d in rig.config.test_depths
            for v in rig.config.test_initial_vergences_deg}
    rows = (tmp_path / "r" / "fixations.csv").read_text().splitlines()
    # fixations after a saccade at frames 10-50 (the checkpoint at 30 is tested on a rig of
    # its own, so the training rig's saccade there is kept)
    assert [int(r.split(",")[0]) for r in rows[1:]] == [10, 20, 30, 40, 50]
    for r in rows[1:]:
        d, sacc, final = (float(x) for x in r.split(",")[1:4])
        assert all(map(math.isfinite, (d, sacc, final)))
    with pytest.raises(FileExistsError, match="finished run"):
        run(spec, tmp_path / "r")
