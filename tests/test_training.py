"""In-process driver: schedule, evaluation leaves training untouched, determinism."""

import io
from typing import NamedTuple

import numpy as np
import pytest

from aec_nodes.agent import AecAgent, AgentConfig
from aec_nodes.bench_learning import main
from aec_nodes.gassom import GassomConfig
from aec_nodes.learning_curves import compare, group_by_seed, read_curve, summarize
from aec_nodes.nac import NacConfig
from aec_nodes.state import load_state
from aec_nodes.rigs import SyntheticPlaneRig
from aec_nodes.saccade_policy import SaccadeChooser
from aec_nodes.training import Trainer, TrainingConfig
from aec_nodes.vergence_eval import EVAL_SEED, evaluate_vergence

SMALL = AgentConfig(gassom=GassomConfig(n_subspaces=16, map_shape=(4, 4)),
                    nac=NacConfig(n_features=64), vergence_code=0)


class CountingRig(SyntheticPlaneRig):
    """Records the schedule events the driver causes."""

    def __init__(self, **kw):
        self.events = []
        super().__init__(**kw)

    def saccade_to_pixel(self, u, v):
        self.events.append("saccade")
        super().saccade_to_pixel(u, v)

    def randomize_scene(self, split="train"):
        self.events.append(f"scene:{split}")
        super().randomize_scene(split)


def _rig(**kw):
    return CountingRig(seed=0, n_train=2, n_test=1, test_inputs=1,
                       test_disparities=(-4, 0, 4), **kw)


def test_schedule_saccades_scene_changes_and_checkpoints():
    rig = _rig()
    rig.events.clear()
    cfg = TrainingConfig(frames=60, frames_per_fixation=10, fixations_per_scene=3,
                         n_checkpoints=2, eval_conditions=None, progress_every=0)
    trainer = Trainer(rig, AecAgent(SMALL, seed=0), cfg, log=None)
    cps = trainer.run()
    assert [c.frame for c in cps] == [0, 30, 60]
    assert all(np.isfinite(c.rmse) and len(c.evaluation.final_errors) == 3 for c in cps)
    # every evaluation ends with a new training scene; fixations 1, 2 after it saccade, and
    # fixation 3 (a scene change by the schedule) coincides with the next evaluation
    assert rig.events == ["scene:train", "saccade", "saccade"] * 2 + ["scene:train"]
    assert trainer.frame_ == 60
    assert len(trainer.fixation_errors_) == 6


def test_evaluation_leaves_agent_state_untouched():
    agent = AecAgent(SMALL, seed=0)
    rig = _rig()
    trainer = Trainer(rig, agent, TrainingConfig(frames=20, n_checkpoints=1, progress_every=0),
                      log=None)
    for _ in range(15):
        trainer.frame_step()
    before = agent.encoder.coarse_bases.copy(), agent.policy.nac.theta_.copy(), \
        agent.policy.nac.rng.bit_generator.state, agent.encoder.scaler.count_
    ev = evaluate_vergence(agent, rig, np.random.default_rng(0))
    after = agent.encoder.coarse_bases, agent.policy.nac.theta_, \
        agent.policy.nac.rng.bit_generator.state, agent.encoder.scaler.count_
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    assert before[2] == after[2] and before[3] == after[3]
    assert ev.unit == "px" and ev.initial_errors.tolist() == [-4.0, 0.0, 4.0]


def test_evaluation_acts_greedily_unless_told_to_sample():
    """The protocol takes the policy's most probable action; sampling is a diagnostic."""
    seen: list[bool] = []

    class Recorder:
        def step(self, left, right, *, new_fixation, learn=True, greedy=False):
            seen.append(greedy)
            return 5, None  # the "0" action: the errors stay the initial ones

    rig = _rig()
    ev = evaluate_vergence(Recorder(), rig, np.random.default_rng(0), iterations=2)
    assert seen and all(seen)
    np.testing.assert_array_equal(ev.final_errors, ev.initial_errors)
    seen.clear()
    evaluate_vergence(Recorder(), rig, np.random.default_rng(0), iterations=2, greedy=False)
    assert seen and not any(seen)


def test_reward_optimum_finds_where_the_reward_is_best():
    """The sweep scores the view it moved to: a reward peaked at +3 px is found at +3, and a
    left/right mismatch measured from the images themselves is smallest at zero disparity."""
    from aec_nodes.vergence_eval import reward_optimum

    rig = _rig()
    result = NamedTuple("Result", [("reward", float), ("errors", dict)])

    class PeakedAt3:
        def encode_frame(self, left, right, *, learn=True):
            assert not learn
            e = rig.vergence_error()
            return result(-abs(e - 3.0), {"fine": abs(e + 2.0), "coarse": 1.0}), None

    class ImageMismatch:
        def encode_frame(self, left, right, *, learn=True):
            mismatch = float(np.mean(np.abs(left.astype(float) - right.astype(float))))
            return result(-mismatch, {"fine": mismatch}), None

    offsets = np.arange(-6, 7)
    peaked = reward_optimum(PeakedAt3(), rig, np.random.default_rng(0), offsets)
    np.testing.assert_array_equal(peaked.errors, [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(peaked.scale_errors["fine"], [-2.0, -2.0, -2.0])
    assert peaked.scale_errors["coarse"].tolist() == [-6.0] * 3  # ties: the first offset
    assert peaked.rmse == pytest.approx(3.0) and peaked.unit == "px"
    seen = reward_optimum(ImageMismatch(), rig, np.random.default_rng(0), offsets)
    np.testing.assert_array_equal(seen.errors, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="two finite offsets"):
        reward_optimum(ImageMismatch(), rig, np.random.default_rng(0), [0.0])
    # with the shift clamped to +-3 px the best reachable error is read back, not the offset
    rig = _rig(shift_limit=3, disparity_range=0)
    clamped = reward_optimum(PeakedAt3(), rig, np.random.default_rng(0), [-6.0, 0.0, 6.0])
    np.testing.assert_array_equal(clamped.errors, [3.0, 3.0, 3.0])


def test_same_seed_same_run():
    def run():
        agent = AecAgent(SMALL, seed=5)
        t = Trainer(_rig(), agent, TrainingConfig(frames=30, n_checkpoints=1, progress_every=10),
                    log=io.StringIO())
        cps = t.run()
        return [c.rmse for c in cps], agent.policy.nac.theta_.copy(), t.log.getvalue()

    (r1, th1, log1), (r2, th2, _) = run(), run()
    assert r1 == r2 and np.array_equal(th1, th2)
    assert "frames 10 fps" in log1 and "checkpoint frame 30" in log1


def test_saccade_chooser_inhibits_return_and_validates():
    chooser = SaccadeChooser("random", np.random.default_rng(0))
    img = np.zeros((240, 320), np.uint8)
    bases = np.zeros((16, 200, 2), np.float32)
    targets = [chooser.choose(img, img, bases) for _ in range(50)]
    assert all(0 <= u < 320 and 0 <= v < 240 for u, v in targets)
    # the current fixation (image centre) is inhibited: no target lands right on it
    assert min(np.hypot(u - 160, v - 120) for u, v in targets) > 2
    with pytest.raises(ValueError, match="saccade policy"):
        SaccadeChooser("nope", np.random.default_rng(0))


def test_bench_learning_prints_results_and_writes_curve(tmp_path, capsys):
    main(["--frames", "20", "--checkpoints", "1", "--env", "synthetic", "--eval-conditions",
          "3", "--final-eval-conditions", "3", "--out", str(tmp_path), "--progress-every", "0",
          "--discount", "0.5", "--weight-decay", "0.002"])
    out = capsys.readouterr().out
    lines = dict(line.split(": ") for line in out.strip().splitlines())
    assert {"rmse_at_0", "rmse_at_20", "rmse_untrained", "rmse_final",
            "frames_to_rmse_below_1"} <= lines.keys()
    assert list(tmp_path.glob("*.csv")) and list(tmp_path.glob("*.png"))
    (state_file,) = tmp_path.glob("agent_*gamma0.5_decay0.002*.npz")
    agent = AecAgent.from_state(load_state(state_file))
    assert agent.config.nac.discount == 0.5 and agent.config.nac.weight_decay == 0.002
    # the final test again, on the saved agent and a fresh rig (the synthetic rig's conditions
    # set the whole view): the printed numbers are its statistics, computed here with numpy
    final = evaluate_vergence(agent, SyntheticPlaneRig(seed=0), np.random.default_rng(EVAL_SEED),
                              max_conditions=3).final_errors  # fmt: skip
    assert final.shape == (3,)
    expected = {"rmse_final": np.sqrt(np.mean(final**2)), "rmse_at_20": np.sqrt(np.mean(final**2)),
                "final_abs_error_median": np.median(np.abs(final)),
                "final_abs_error_max": np.abs(final).max(),
                "final_fraction_within_1": np.mean(np.abs(final) < 1.0)}  # fmt: skip
    for key, value in expected.items():
        assert float(lines[key]) == pytest.approx(value, abs=5e-5), key  # printed with 4 decimals


def test_bench_learning_compare_overlays_saved_curves(tmp_path, capsys):
    main(["--frames", "10", "--checkpoints", "1", "--env", "synthetic", "--eval-conditions",
          "2", "--final-eval-conditions", "2", "--out", str(tmp_path), "--progress-every", "0"])
    (csv_file,) = tmp_path.glob("learning_curve_*.csv")
    frames, rmse, unit = read_curve(csv_file)
    printed = dict(line.split(": ") for line in capsys.readouterr().out.strip().splitlines())
    assert frames == [0, 10] and unit == "px"
    assert rmse[-1] == pytest.approx(float(printed["rmse_final"]), abs=1e-4)
    out = tmp_path / "both.png"
    assert main(["--compare", str(csv_file), str(csv_file), "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    other = tmp_path / "deg.csv"
    other.write_text("frame,rmse_deg,conditions\n0,3.5,42\n")
    with pytest.raises(ValueError, match="one unit"):
        compare([csv_file, other], tmp_path / "mixed.png")
    with pytest.raises(SystemExit):  # not a curve: argparse error, exit status 2
        main(["--compare", str(tmp_path / "both.png"), "--out", str(out)])


def test_compare_groups_the_seeds_of_one_set_up():
    labels = ["head_lbaim_zscore_seed0", "head_random_zscore_seed0", "head_lbaim_zscore_seed12",
              "pairs_lbaim_zscore_fresh-20_20_seed0", "my_run"]
    assert group_by_seed(labels) == {
        "head_lbaim_zscore": ["head_lbaim_zscore_seed0", "head_lbaim_zscore_seed12"],
        "head_random_zscore": ["head_random_zscore_seed0"],
        "pairs_lbaim_zscore_fresh-20_20": ["pairs_lbaim_zscore_fresh-20_20_seed0"],
        "my_run": ["my_run"],
    }


def test_summarize_gives_medians_per_set_up_and_who_gets_below_1_first():
    frames = [0, 10, 20, 30]
    curves = {
        "head_lbaim_seed0": (frames, [4.0, 0.8, 0.5, 0.4]),  # below 1 at 10
        "head_lbaim_seed1": (frames, [4.0, 2.0, 0.9, 3.0]),  # at 20, ends high
        "head_lbaim_seed2": (frames, [4.0, 2.0, 2.0, 2.0]),  # never
        "head_random_seed0": (frames, [4.0, 2.0, 0.6, 0.5]),  # at 20: lbaim first
        "head_random_seed1": (frames, [4.0, 0.7, 0.6, 0.5]),  # at 10: random first
        "head_random_seed2": (frames, [4.0, 3.0, 3.0, 3.0]),  # never, like lbaim
        "head_random_seed7": (frames, [4.0, 0.5, 0.5, 0.5]),  # no lbaim partner: not paired
    }
    out = summarize(curves)
    assert out["head_lbaim_seeds"] == "3" and out["head_random_seeds"] == "4"
    assert float(out["head_lbaim_rmse_final_median"]) == pytest.approx(2.0)
    assert float(out["head_random_rmse_final_median"]) == pytest.approx(0.5)
    trained_mean = np.mean([2.0, 0.9, 3.0])  # seed 1's checkpoints after frame 0
    assert float(out["head_lbaim_rmse_mean_median"]) == pytest.approx(trained_mean, abs=1e-4)
    assert out["head_lbaim_frames_to_rmse_below_1_median"] == "20"
    assert out["head_random_frames_to_rmse_below_1_median"] == "15"
    assert out["paired_seeds"] == "3"
    assert (out["head_lbaim_below_1_first"], out["head_random_below_1_first"],
            out["below_1_same_checkpoint"], out["below_1_neither"]) == ("1", "1", "0", "1")
    tie = summarize({"a_seed0": (frames, [4.0, 0.5, 0.5, 0.5]),
                     "b_seed0": (frames, [4.0, 0.9, 2.0, 2.0])})
    assert (tie["a_below_1_first"], tie["b_below_1_first"], tie["below_1_same_checkpoint"],
            tie["below_1_neither"]) == ("0", "0", "1", "0")
    never = summarize({"a_seed0": (frames, [4.0, 2.0, 2.0, 2.0])})
    assert never["a_frames_to_rmse_below_1_median"] == "none" and "paired_seeds" not in never


def test_summarize_reports_how_stable_runs_end():
    """Worst of the last 5 checkpoints, seeds meeting 0.5 at the end and from half the run on,
    and the final robust figures, on curves whose answers are counted by hand."""
    frames = [0, 10, 20, 30, 40, 50, 60]
    curves = {
        "h_seed0": (frames, [4.0, 2.0, 0.3, 0.2, 0.4, 0.3, 0.2]),  # stable from 20: worst 0.4
        "h_seed1": (frames, [4.0, 0.3, 0.3, 0.3, 2.0, 0.3, 0.3]),  # ends low, flips at 40
        "h_seed2": (frames, [4.0, 0.3, 0.3, 0.3, 0.3, 0.3, 1.2]),  # ends high
    }
    robust = {"h_seed0": {"median_abs": [9.0] * 6 + [0.1], "within_1": [0.0] * 6 + [1.0]},
              "h_seed1": {"median_abs": [9.0] * 6 + [0.3], "within_1": [0.0] * 6 + [0.9]},
              "h_seed2": {"median_abs": [9.0] * 6 + [0.2], "within_1": [0.0] * 6 + [0.5]}}
    out = summarize(curves, robust)
    # worst of the last five: 0.4, 2.0, 1.2 -> median 1.2
    assert float(out["h_rmse_worst_last_5_median"]) == pytest.approx(1.2)
    assert out["h_seeds_final_at_most_0.5"] == "2/3"
    assert out["h_seeds_second_half_at_most_0.5"] == "1/3"  # frames 30-60: only seed 0
    assert float(out["h_final_median_abs_median"]) == pytest.approx(0.2)
    assert float(out["h_final_within_1_median"]) == pytest.approx(0.9)
    assert "h_final_median_abs_median" not in summarize(curves)  # old CSVs: no columns


def test_scene_changes_every_fixations_per_scene():
    rig = _rig()
    rig.events.clear()
    cfg = TrainingConfig(frames=60, fixations_per_scene=2, n_checkpoints=1, progress_every=0)
    Trainer(rig, AecAgent(SMALL, seed=0), cfg, log=None).run()
    assert rig.events == ["scene:train", "saccade"] * 3 + ["scene:train"]


def test_reset_on_scene_uses_rig_reset():
    rig = _rig()
    calls = []
    original = rig.reset
    rig.reset = lambda seed=None: (calls.append(seed), original(seed))
    rig.events.clear()
    cfg = TrainingConfig(frames=40, fixations_per_scene=2, n_checkpoints=1, progress_every=0,
                         reset_on_scene=True)
    Trainer(rig, AecAgent(SMALL, seed=0), cfg, log=None).run()
    assert calls == [None]  # fixation 2 is a scene change; the one at 40 is the evaluation's


def _first_changes_after_saccades(rig):
    """Watch ``rig``: the list fills with (delta, vergence error after it) for the first
    vergence change after each saccade (a fresh disparity, a kick, or the policy's action)."""
    changes, moved = [], [False]
    saccade, delta = rig.saccade_to_pixel, rig.apply_vergence_delta

    def saccade_to_pixel(u, v):
        saccade(u, v)
        moved[0] = True

    def apply_vergence_delta(d):
        delta(d)
        if moved[0]:
            changes.append((d, rig.vergence_error()))
            moved[0] = False

    rig.saccade_to_pixel, rig.apply_vergence_delta = saccade_to_pixel, apply_vergence_delta
    return changes


def test_fresh_disparity_sets_the_error_after_every_saccade_only():
    """The diagnostic re-draws the vergence error right after each saccade (from the ground
    truth); scene changes and the policy's actions within a fixation leave it alone."""
    def run(fresh):
        rig = _rig()
        changes = _first_changes_after_saccades(rig)
        cfg = TrainingConfig(frames=100, fixations_per_scene=5, n_checkpoints=1,
                             progress_every=0, fresh_disparity=fresh)
        Trainer(rig, AecAgent(SMALL, seed=0), cfg, log=None).run()
        return [error for _, error in changes]

    fresh = run((-12.0, -8.0))  # a range the untrained policy's first step cannot produce
    assert len(fresh) == 8 and all(-12.0 <= e <= -8.0 for e in fresh), fresh
    assert len(set(fresh)) > 1  # drawn, not fixed
    kept = run(None)
    assert not all(-12.0 <= e <= -8.0 for e in kept), kept
    with pytest.raises(ValueError, match="low <= high"):
        TrainingConfig(fresh_disparity=(5.0, -5.0))


@pytest.mark.parametrize("r", [3, -5])
def test_synthetic_rig_and_stereo_pairs_agree_on_the_disparity_sign(r):
    """At retinal disparity r both rigs show right pixel c = left pixel c - r, so a policy
    learned on one means the same on the other (found wrong once: the pairs-trained policy
    then diverged on the synthetic planes)."""
    from sim_head.pairs_dataset import InMemoryPairs, StereoPair
    from sim_head.stereo_pairs import StereoPairConfig, StereoPairSimulator

    from aec_nodes.rigs import pink_texture

    d = 12  # the pair's constant true disparity: right image column x - d shows left column x
    tex = pink_texture((480, 700), np.random.default_rng(0))
    pair = StereoPair(tex[:, 30:670], tex[:, 30 + d : 670 + d],
                      np.full((480, 640), d, np.float32), "plane")  # fmt: skip
    sim = StereoPairSimulator(InMemoryPairs([pair], [pair]), StereoPairConfig(), seed=0)
    sim.set_fixation(320, 240, shift=d + r)
    synthetic = SyntheticPlaneRig(seed=0, n_train=1, n_test=1)
    synthetic.shift = synthetic.disparity + r
    for rig in (sim, synthetic):
        assert rig.vergence_error() == r
        left, right = rig.render()
        c = np.arange(40, 280)
        np.testing.assert_array_equal(right[:, c], left[:, c - r])


def test_head_learning_rig_verges_within_the_training_range():
    import math

    from aec_nodes.rigs import make_rig
    from sim_head.kinematics import HEAD_VERGENCE_LIMITS_DEG

    rig = make_rig("head", seed=0)
    try:
        lo, hi = HEAD_VERGENCE_LIMITS_DEG
        # the range covers every scene depth's ideal vergence and the Fig. 5 initial vergences
        assert lo <= min(rig.config.test_initial_vergences_deg)
        assert max(rig.config.test_initial_vergences_deg) < hi
        near = math.degrees(2 * math.atan(0.034 / min(rig.config.test_depths)))
        assert near < hi
        for _ in range(20):
            rig.apply_vergence_delta(max(rig.vergence_actions))
        assert math.degrees(rig.pose.vergence) == pytest.approx(hi)
        for _ in range(40):
            rig.apply_vergence_delta(min(rig.vergence_actions))
        assert math.degrees(rig.pose.vergence) == pytest.approx(lo)
    finally:
        rig.close()


def test_pairs_learning_rig_keeps_test_conditions_unclamped():
    from aec_nodes.rigs import PAIRS_SHIFT_LIMITS, make_rig

    rig = make_rig("pairs", seed=0, n_train=2, n_test=2)
    assert rig.config.shift_limits == PAIRS_SHIFT_LIMITS
    setups = list(rig.test_conditions(np.random.default_rng(0)))[:42]
    for setup in setups:
        setup()
        assert PAIRS_SHIFT_LIMITS[0] <= rig.shift <= PAIRS_SHIFT_LIMITS[1]
    # every initial retinal disparity of the protocol is reached (none clamped to a limit)
    initial = []
    for setup in setups[:21]:
        setup()
        initial.append(rig.vergence_error())
    expected = np.asarray(rig.config.test_disparities, float)
    np.testing.assert_allclose(initial, expected, atol=0.5)
    for _ in range(20):
        rig.apply_vergence_delta(max(rig.vergence_actions))
    assert rig.shift == PAIRS_SHIFT_LIMITS[1]


def test_make_rig_one_surface_test_only_for_pairs():
    from aec_nodes.rigs import make_rig

    with pytest.raises(ValueError, match="only for env 'pairs'"):
        make_rig("synthetic", test_max_disparity_spread=1.0)
    rig = make_rig("pairs", seed=0, n_train=1, n_test=1, test_max_disparity_spread=1.0)
    assert rig.config.test_max_disparity_spread == 1.0


def test_bench_learning_pairs_planes_sets_the_clutter_of_the_generated_pairs(tmp_path,
                                                                          monkeypatch):
    """``--pairs-planes 0`` leaves only the background (one disparity in every pixel), for the
    training rig, its evaluation rig and the one-surface test rig alike."""
    import aec_nodes.rigs as rigs
    from aec_nodes.rigs import pairs_rig_kwargs
    from sim_head.pairs_dataset import TsukubaLikePairs

    pairs = {n: TsukubaLikePairs(n_train=1, n_test=0, **pairs_rig_kwargs(n)) for n in (0, 16)}
    spread = {n: np.ptp(pairs[n].get("train", 0).disparity) for n in pairs}
    assert spread[0] < 0.5 < spread[16]
    assert pairs[0].config.size == pairs[16].config.size
    assert pairs_rig_kwargs(None) == {}
    made = []

    def small_pairs_rig(env, seed=0, **kwargs):
        made.append(kwargs["config"].scene.n_planes)
        return make_rig(env, seed, n_train=2, n_test=2, **kwargs)

    make_rig = rigs.make_rig
    monkeypatch.setattr(rigs, "make_rig", small_pairs_rig)
    main(["--env", "pairs", "--pairs-planes", "0", "--frames", "10", "--checkpoints", "1",
          "--eval-conditions", "2", "--final-eval-conditions", "2", "--progress-every", "0",
          "--out", str(tmp_path)])
    assert made == [0, 0, 0, 0]  # training, evaluation, one-surface and no-depth-edge rigs
    assert list(tmp_path.glob("learning_curve_pairs_random_zscore_planes0_seed0.csv"))
    with pytest.raises(SystemExit):  # argparse error: the option is for the pairs only
        main(["--env", "head", "--pairs-planes", "2"])


def test_bench_learning_natural_pairs_tests_without_depth_edges(tmp_path, monkeypatch, capsys):
    """On pairs_natural ``rmse_final`` is the no-depth-edge test, and the paper's protocol (any
    fixation) is printed beside it from a rig of its own; ``--test-max-step inf`` swaps them."""
    import aec_nodes.rigs as rigs

    made = []

    def small_rig(env, seed=0, **kwargs):
        rig = make_rig(env, seed, n_train=2, n_test=2, **kwargs)
        made.append(rig.config.test_max_disparity_step)
        return rig

    make_rig = rigs.make_rig
    monkeypatch.setattr(rigs, "make_rig", small_rig)
    args = ["--env", "pairs", "--world", "pairs_natural", "--frames", "10", "--checkpoints", "1",
            "--eval-conditions", "2", "--final-eval-conditions", "2", "--progress-every", "0",
            "--out", str(tmp_path)]
    lines = {}
    for extra in ([], ["--test-max-step", "inf"]):
        made.clear()
        main(args + extra)
        lines[bool(extra)] = dict(line.split(": ") for line in
                                  capsys.readouterr().out.splitlines() if ": " in line)
        # training (the world's test is not its business), evaluation, one-surface, and the
        # other of the two tests
        assert made == ([1.0, 1.0, 1.0, None] if not extra else [1.0, None, 1.0, 1.0])
    default, anywhere = lines[False], lines[True]
    assert default["rmse_final"] == default["rmse_final_no_depth_edge"]
    assert anywhere["rmse_final"] == anywhere["rmse_final_any_fixation"]
    assert default["rmse_final_any_fixation"] == anywhere["rmse_final"]
    assert anywhere["rmse_final_no_depth_edge"] == default["rmse_final"]


def test_vergence_start_sets_the_heads_vergence_after_a_share_of_the_saccades():
    import math

    from aec_nodes.agent import AecAgent
    from aec_nodes.rigs import make_rig
    from aec_nodes.training import VERGENCE_START_STREAM, Trainer, TrainingConfig

    with pytest.raises(ValueError, match="vergence_start"):
        TrainingConfig(vergence_start=(0.0, 0.0, 10.0))
    with pytest.raises(ValueError, match="vergence_start"):
        TrainingConfig(vergence_start=(0.5, 10.0, 0.0))
    rig = make_rig("head", seed=4)
    trainer = Trainer(rig, AecAgent(seed=4), TrainingConfig(frames=20, vergence_start=(1.0, 0.0, 10.0)),
                      seed=4, log=None)
    draws = np.random.default_rng([4, VERGENCE_START_STREAM])  # the trainer's own stream
    for fixation in (1, 2, 3):
        trainer.frame_ = 10 * fixation
        trainer.between_fixations()
        assert draws.random() < 1.0
        want = draws.uniform(0.0, 10.0)
        assert math.degrees(rig.pose.vergence) == pytest.approx(want, abs=1e-9)
    with pytest.raises(ValueError, match="head rig"):
        Trainer(make_rig("synthetic", seed=0), AecAgent(seed=0),
                TrainingConfig(frames=20, vergence_start=(0.5, 0.0, 10.0)), log=None)


def test_with_an_eval_rig_checkpoints_leave_training_untouched():
    """Tests on a second rig: the learned weights and the training errors are those of a run
    tested only at the end, as in the graph (checkpoints tested offline). Tested on the
    training rig instead, each checkpoint gives it a new scene, and the run changes."""
    def run(n_checkpoints, separate):
        cfg = TrainingConfig(frames=60, frames_per_fixation=10, fixations_per_scene=3,
                             n_checkpoints=n_checkpoints, eval_conditions=None, progress_every=0)
        trainer = Trainer(_rig(), AecAgent(SMALL, seed=0), cfg, log=None,
                          eval_rig=_rig() if separate else None)
        trainer.run()
        return trainer.agent.policy.nac.theta_.copy(), trainer.fixation_errors_

    theta_1, errors_1 = run(1, True)
    theta_3, errors_3 = run(3, True)
    np.testing.assert_array_equal(theta_1, theta_3)
    assert errors_1 == errors_3
    _, errors_shared = run(3, False)
    assert errors_shared != errors_1


def test_vergence_kick_moves_the_vergence_after_a_share_of_the_saccades():
    """After about ``share`` of the saccades the vergence changes by up to +-amplitude, both
    ways; within a fixation and at scene changes nothing is added."""
    def errors_after_saccades(kick):
        rig = _rig()
        changes = _first_changes_after_saccades(rig)
        cfg = TrainingConfig(frames=400, fixations_per_scene=40, n_checkpoints=1,
                             progress_every=0, vergence_kick=kick)
        Trainer(rig, AecAgent(SMALL, seed=0), cfg, seed=3, log=None).run()
        return [d for d, _ in changes]

    actions = set(_rig().vergence_actions)
    plain = errors_after_saccades(None)
    assert set(plain) <= actions  # only the policy's own actions
    kicked = errors_after_saccades((0.5, 20.0))
    extra = [d for d in kicked if d not in actions]
    assert 0.25 * len(kicked) < len(extra) < 0.75 * len(kicked)
    assert min(extra) < -5 and max(extra) > 5 and max(abs(d) for d in extra) <= 20
    with pytest.raises(ValueError, match="vergence_kick"):
        TrainingConfig(vergence_kick=(0.5, 0.0))
