"""The selection effects: LBAIM's preference, Fig. 11's baselines, the sharpenings, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from aec_nodes.aim_basis import pink_noise
from aec_nodes.evaluation.selection import PolicyEffects, fig11_terms, selection_values
from aec_nodes.saccades import sampling_entropy_ratio
from aec_nodes.saliency import (
    SaliencyConfig,
    make_saliency,
    response_maps,
    saliency_support,
)
from aec_nodes.selection_effects import main

H, W = 240, 320


def _two_surfaces() -> tuple[np.ndarray, np.ndarray]:
    """One texture on two surfaces: the left half at zero disparity (the fixated one), the right
    half 8 px nearer (shifted between the eyes), like the paper's Fig. 10."""
    tex = (pink_noise((H, W + 16), np.random.default_rng(5)) * 255).astype(np.uint8)
    left = tex[:, :W].copy()
    right = left.copy()
    right[:, W // 2 :] = tex[:, W // 2 + 8 : W + 8]
    return left, right


def _disparity_bases(n: int = 25) -> np.ndarray:
    """(n, 200, 2) binocular subspaces tuned away from zero disparity: (g, -g) / sqrt(2) pairs,
    which give exactly zero energy for a patch that is the same in both eyes."""
    rng = np.random.default_rng(0)
    out = np.zeros((n, 200, 2), np.float32)
    for k in range(n):
        q, _ = np.linalg.qr(rng.standard_normal((100, 2)))
        out[k, :100], out[k, 100:] = q / np.sqrt(2), -q / np.sqrt(2)
    return out


def _share_on_right_half(s: np.ndarray) -> float:
    """Saliency per pixel on the right surface over that on both (patches across the edge out)."""
    support = saliency_support("lbaim", s.shape)
    cols = np.arange(W)[None, :]
    a = s[support & (cols < W // 2 - 24)].mean()
    b = s[support & (cols >= W // 2 + 24)].mean()
    return float(b / (a + b))


@pytest.mark.parametrize("fixated_col", [60, 260])
def test_lbaim_puts_more_saliency_than_gbaim_on_the_surface_not_fixated(fixated_col) -> None:
    left, right = _two_surfaces()
    maps = response_maps(left, right, _disparity_bases())
    fixation = (H / 2, float(fixated_col))
    lbaim = _share_on_right_half(make_saliency("lbaim")(maps=maps, fixation=fixation))
    gbaim = _share_on_right_half(make_saliency("gbaim")(maps=maps, fixation=fixation))
    if fixated_col < W // 2:  # fixating the left surface: the right one is the other surface
        assert lbaim > gbaim + 0.05
    else:  # fixating the right one: LBAIM turns to the left surface, GBAIM cannot
        assert lbaim < gbaim - 0.05


def test_saliency_support_is_the_paper_maps_non_zero_region() -> None:
    sup = saliency_support("gbaim", (H, W))
    rows, cols = np.nonzero(sup.any(axis=1))[0], np.nonzero(sup.any(axis=0))[0]
    # 51 x 71 patches of 10x10 coarse pixels, centred 5 coarse pixels (20 px) from the corner
    assert (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1) == (20, 20 + 4 * 51, 20,
                                                                         20 + 4 * 71)
    maps = response_maps(*_two_surfaces(), _disparity_bases(3))
    s = make_saliency("gbaim")(maps=maps)
    assert (s[~sup] == 0).all() and (s[sup] > 0).mean() > 0.5
    assert saliency_support("itti", (H, W)).all()
    with pytest.raises(ValueError, match="kind"):
        saliency_support("nope", (H, W))


def test_fig11_nonborder_baseline_of_a_constant_map_is_one() -> None:
    """A constant map with the paper's zero border, disparity = column (px), fixation at column
    160: E_S = mean |c - 160| over columns 20..303 = (140*141/2 + 143*144/2) / 284; random over
    the whole image = (160*161/2 + 159*160/2) / 320 = 80."""
    support = saliency_support("lbaim", (H, W))
    disparity = np.broadcast_to(np.arange(W, dtype=np.float64), (H, W))
    policy, whole, nonborder = fig11_terms(support * 3.0, disparity, (120, 160), support)
    assert policy == pytest.approx((140 * 141 / 2 + 143 * 144 / 2) / 284)
    assert whole == pytest.approx(80.0)
    assert nonborder == pytest.approx(policy)
    e = PolicyEffects("lbaim", dd_policy=[policy] * 3, dd_random=[whole] * 3,
                      dd_random_support=[nonborder] * 3, entropy_bits=[5.0, 6.0, 7.0])
    v = selection_values({"lbaim": e})
    assert v["fig11_ratio_nonborder_lbaim"] == pytest.approx(1.0)
    assert v["fig11_ratio_lbaim"] == pytest.approx(20166 / 284 / 80)
    assert v["fig7_entropy_median_lbaim"] == 6.0


def test_sharpenings_concentrate_eq_19_and_are_off_by_default() -> None:
    left, right = _two_surfaces()
    maps = response_maps(left, right, _disparity_bases())
    fixation = (H / 2, 60.0)
    assert SaliencyConfig().sharpen == "none"
    ratios = {}
    for how in ("none", "smooth_square", "stretch"):
        s = make_saliency("gbaim", SaliencyConfig(sharpen=how))(maps=maps, fixation=fixation)
        assert np.isfinite(s).all() and s.min() >= 0
        ratios[how] = sampling_entropy_ratio(s, saliency_support("gbaim", (H, W)))
    assert ratios["smooth_square"] < ratios["none"] and ratios["stretch"] < ratios["none"]
    stretched = make_saliency("gbaim", SaliencyConfig(sharpen="stretch"))(maps=maps)
    plain = make_saliency("gbaim")(maps=maps)
    sup = saliency_support("gbaim", (H, W))
    np.testing.assert_allclose(stretched[sup], plain[sup] - plain[sup].min(), atol=1e-4)
    with pytest.raises(ValueError, match="sharpen"):
        SaliencyConfig(sharpen="nope")
    with pytest.raises(ValueError, match="released"):
        SaliencyConfig(variant="released", sharpen="stretch")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policies", "random,saliency"], "expected policies"),
        (["--frames", "0"], "--frames >= 1"),
        (["--world", "no_such_world"], "world"),
        (["--scenes", "0"], "scenes"),
        (["--env", "moon"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(tmp_path, capsys, args,
                                                               message) -> None:
    out = tmp_path / "out"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("selection_effects: error:") and message in err[0]
    assert not out.exists()


def test_a_tiny_run_prints_every_figure_and_writes_json_and_charts(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["--env", "head", "--frames", "12", "--scenes", "1", "--fixations", "2",
                 "--policies", "random,lbaim", "--out", str(out)]) == 0
    lines = dict(line.split(": ") for line in capsys.readouterr().out.strip().splitlines())
    for name in ("fig7_entropy_median", "fig11_ratio", "fig11_ratio_nonborder",
                 "sampling_entropy_ratio"):
        assert {f"{name}_random", f"{name}_lbaim"} <= lines.keys()
    assert float(lines["fig11_ratio_random"]) == pytest.approx(1.0, abs=1e-3)
    assert float(lines["clamped_share_lbaim"]) == 0
    data = json.loads((out / "selection_effects.json").read_text())
    assert data["policies"] == ["random", "lbaim"] and len(data["samples"]["lbaim"]
                                                            ["entropy_bits"]) == 2
    assert {p.name for p in out.glob("*.png")} == {"fig7_entropy.png", "fig11_ratio.png",
                                                    "sampling_entropy_ratio.png"}
    # measuring again with the saved bases needs no training and gives the same numbers
    again = tmp_path / "again"
    assert main(["--env", "head", "--frames", "1", "--scenes", "1", "--fixations", "2",
                 "--policies", "random,lbaim", "--bases", str(out / "agent.npz"),
                 "--out", str(again)]) == 0
    lines2 = dict(line.split(": ") for line in capsys.readouterr().out.strip().splitlines())
    assert lines2 == lines and not math.isnan(float(lines["fig11_ratio_lbaim"]))


@pytest.mark.parametrize("version", [-0.4, 0.0, 0.4])
def test_bag_fig11_vergence_demand_matches_the_simulator_at_eccentric_gaze(version) -> None:
    """The recorded runs' Fig. 11 computes disparity from depth and the left eye's pan: at the
    centre pixel it is the ideal vergence the simulator's ground truth gives."""
    from aec_nodes.evaluation.metrics import vergence_demand
    from sim_head.head import HeadConfig, HeadSimulator
    from sim_head.kinematics import HeadPose

    sim = HeadSimulator(HeadConfig(), seed=0)
    sim.set_pose(HeadPose(0.1, version, 0.05))
    demand = vergence_demand(sim.depth_images()[0], sim.camera.K, 0.068, version + 0.025)
    assert demand[119, 159] == pytest.approx(math.degrees(sim.ideal_vergence()), abs=0.02)


def test_paper_maps_ignore_contrast_where_the_released_maps_follow_it() -> None:
    """Why the paper-text BAIM does not prefer textured windows (Fig. 7 on the natural worlds):
    its patches are normalised to unit variance, so a faint, nearly textureless half responds
    as variedly as a textured one; the released code's raw patches keep the contrast."""
    rng = np.random.default_rng(1)
    tex = pink_noise((H, W), rng) - 0.5
    faint = 0.5 + np.where(np.arange(W)[None, :] < W // 2, tex, 0.03 * tex)
    img = (np.clip(faint, 0, 1) * 255).astype(np.uint8)
    bases = np.linalg.qr(rng.standard_normal((25, 200, 2)))[0].astype(np.float32)
    shares = {}
    for variant in ("paper", "released"):
        maps = response_maps(img, img, bases, variant)
        s = make_saliency("gbaim", SaliencyConfig(variant=variant))(maps=maps, left=img)
        shares[variant] = 1.0 - _share_on_right_half(s)  # the textured (left) half's share
    assert abs(shares["paper"] - 0.5) < 0.1
    assert shares["released"] > 0.8


def test_an_out_file_or_misshapen_bases_are_refused_before_any_work(tmp_path, capsys) -> None:
    a_file = tmp_path / "taken"
    a_file.write_text("keep me")
    assert main(["--frames", "5", "--out", str(a_file)]) == 2
    assert "folder" in capsys.readouterr().err and a_file.read_text() == "keep me"
    bad = tmp_path / "bases.npz"
    np.savez(bad, bases=np.zeros((4, 100, 2), np.float32))
    out = tmp_path / "out"
    assert main(["--bases", str(bad), "--out", str(out)]) == 2
    assert "(N, 200, 2)" in capsys.readouterr().err and not out.exists()
