"""Named worlds (sim_head.worlds), the room layout and the world report (sim_head.world_stats)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from sim_head.camera import CameraModel
from sim_head.head import HeadConfig, HeadSimulator
from sim_head.kinematics import HeadPose, camera_poses
from sim_head.pairs_dataset import TsukubaLikeConfig, TsukubaLikePairs
from sim_head.render_fast import render_view
from sim_head.scene import RoomConfig, SceneConfig, random_scene, scene_textures
from sim_head.textures import TextureBank, window_entropy
from sim_head.world_stats import affine_residual, sample_fixations
from sim_head.worlds import get_world, world_names


def _natural_head(seed: int) -> HeadSimulator:
    return HeadSimulator(HeadConfig(**get_world("head_natural").rig_kwargs()), seed=seed)


def test_registry_names_and_errors():
    assert {"head_natural", "pairs_natural", "head_control", "pairs_control"} <= set(world_names())
    assert set(world_names("head")) >= {"head_natural", "head_control"}
    with pytest.raises(ValueError, match="expected a world name from .* got 'attic'"):
        get_world("attic")
    with pytest.raises(ValueError, match="expected a world for env 'head'"):
        get_world("pairs_natural", "head")


def test_head_control_renders_the_default_layout_bit_for_bit():
    # the head's default layout: random_scene with the default config (planes 0.4-2 m) and
    # bank, drawn from default_rng(seed) for the first training scene, seen from the default
    # pose
    seed = 5
    sim = HeadSimulator(HeadConfig(**get_world("head_control").rig_kwargs()), seed=seed)
    cam = CameraModel()
    scene = random_scene(TextureBank(("procedural", "skimage")), "train",
                         np.random.default_rng(seed), cam, SceneConfig(), 0)
    for view, pose in zip(sim.images(), camera_poses(HeadConfig().default_pose)):
        assert np.array_equal(view, render_view(scene, pose, cam, with_depth=False).image)
    sim.close()


def test_pairs_control_renders_the_old_layout_bit_for_bit():
    kwargs = get_world("pairs_control").rig_kwargs()
    pair = TsukubaLikePairs(2, 1, seed=3, **kwargs).render("test", 0)
    cfg = TsukubaLikeConfig()
    scene = random_scene(TextureBank(), "test", np.random.default_rng([3, 1, 0]), cfg.camera,
                         cfg.scene, 0)
    left, right = (render_view(scene, p, cfg.camera) for p in cfg.camera_poses())
    assert np.array_equal(pair.left, left.image) and np.array_equal(pair.right, right.image)
    assert np.array_equal(pair.disparity, cfg.disparity_from_depth(left.depth), equal_nan=True)


def test_natural_head_is_deterministic_and_split_pure():
    a, b, c = _natural_head(3), _natural_head(3), _natural_head(4)
    for sim in (a, b, c):
        sim.set_pose(HeadPose(-0.2, 0.1, 0.07))
    assert all(np.array_equal(x, y) for x, y in zip(a.images(), b.images()))
    assert not np.array_equal(a.images()[0], c.images()[0])
    for split in ("train", "test"):
        for _ in range(3):
            a.randomize_scene(split)
            assert {a.bank.split_of(n) for n in a.scene.texture_names} == {split}
    for sim in (a, b, c):
        sim.close()


def _closest_distance(plane) -> float:
    """Distance from the origin (between the eyes) to the nearest point of the rectangle."""
    rel = -plane.corner
    s = min(max(float(rel @ plane.u_axis), 0.0), plane.width)
    r = min(max(float(rel @ plane.v_axis), 0.0), plane.height)
    return float(np.linalg.norm(plane.corner + s * plane.u_axis + r * plane.v_axis))


@pytest.mark.parametrize("pitch", [0.0, 12.0])
def test_room_surfaces_face_the_viewer_and_stay_fixatable(pitch):
    bank = TextureBank(("photo_crops", "dead_leaves", "low_texture"), n_generated=(8, 4))
    cfg = RoomConfig(pitch_deg=pitch)
    rng = np.random.default_rng(11)
    kinds = set()
    for index in range(12):
        expected = [name for name, _ in scene_textures(bank, "train", copy_of(rng), cfg)]
        scene = random_scene(bank, "train", rng, CameraModel(), cfg, index)
        assert list(scene.texture_names) == expected  # what the head preloads is what is drawn
        assert len(scene.planes) >= 4 + 3  # the room, and a face or more of each object
        for plane in scene.planes:
            # seen unmirrored from the eyes: the normal points away from them
            assert float(plane.center @ plane.normal) > 0
            # nearest surface 0.5 m or more: the eyes can fixate it (7.8 deg of vergence)
            assert _closest_distance(plane) >= 0.5 - 1e-9
        kinds |= {n.split("/")[0] for n in scene.texture_names}
    assert kinds == {"photo_crops", "dead_leaves", "low_texture"}


def copy_of(rng: np.random.Generator) -> np.random.Generator:
    import copy

    return copy.deepcopy(rng)


def test_room_config_bad_input():
    with pytest.raises(ValueError, match="n_objects"):
        RoomConfig(n_objects=(4, 2))
    with pytest.raises(ValueError, match="texture_weights"):
        RoomConfig(texture_weights=(("wall", (("low_texture", 1.0),)),))
    bank = TextureBank(("procedural",), n_procedural=(2, 1), size=64)
    with pytest.raises(ValueError, match="expected the texture bank to hold source"):
        random_scene(bank, "train", np.random.default_rng(0), CameraModel(), RoomConfig())


def test_fig5_test_planes_keep_their_geometry_in_the_natural_world():
    one = {"test_textures_per_condition": 1}
    natural = HeadSimulator(HeadConfig(**get_world("head_natural").rig_kwargs(), **one), seed=0)
    control = HeadSimulator(HeadConfig(texture_sources=("procedural",), n_procedural=(2, 2),
                                       texture_size=64, **one), seed=0)
    setups = [list(sim.test_conditions(np.random.default_rng(1))) for sim in (natural, control)]
    assert len(setups[0]) == len(setups[1])
    for a, b in list(zip(*setups))[::7]:
        a(), b()
        assert a.condition["depth_m"] == b.condition["depth_m"]
        pa, pb = natural.scene.planes, control.scene.planes
        assert len(pa) == len(pb) == 1
        assert np.array_equal(pa[0].center, pb[0].center) and pa[0].width == pb[0].width
        assert natural.pose == control.pose
        assert natural.bank.split_of(pa[0].name) == "test"
    natural.close()
    control.close()


def test_affine_residual():
    yy, xx = np.mgrid[:55, :55]
    assert affine_residual(3.0 + 0.2 * xx - 0.05 * yy) < 1e-9
    step = np.where(xx < 20, 10.0, 12.0)
    assert affine_residual(step) > 0.5
    assert affine_residual(np.full((5, 5), np.nan)) == math.inf


@pytest.mark.parametrize(("natural", "control"), [("head_natural", "head_control"),
                                                  ("pairs_natural", "pairs_control")])
def test_natural_worlds_spread_the_window_entropy(natural, control):
    ent = {}
    for world in (natural, control):
        samples = sample_fixations(world, 30, seed=0, per_scene=10)
        ent[world] = np.array([window_entropy(s.window, 55) for s in samples])
    iqr = {w: float(np.subtract(*np.percentile(e, [75, 25]))) for w, e in ent.items()}
    assert iqr[natural] > iqr[control] + 1.0
    assert np.mean(ent[natural] < 5.0) >= 0.2 > np.mean(ent[control] < 5.0)


def test_head_natural_fixations_within_the_learning_vergence_range():
    from sim_head.kinematics import HEAD_VERGENCE_LIMITS_DEG

    samples = sample_fixations("head_natural", 30, seed=2, per_scene=5)
    disp = np.array([s.disparity for s in samples])
    assert np.all(np.isfinite(disp))
    assert HEAD_VERGENCE_LIMITS_DEG[0] < disp.min() and disp.max() < HEAD_VERGENCE_LIMITS_DEG[1]


def test_world_stats_cli(tmp_path, capsys):
    from sim_head.world_stats import main

    assert main(["--world", "head_control", "--fixations", "3", "--out", str(tmp_path)]) == 0
    out = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines())
    for key in ("entropy_median_bits", "entropy_iqr_bits", "entropy_share_below_5_bits",
                "one_surface_share", "disparity_min", "disparity_max"):
        float(out[key])
    assert out["fixations"] == "3" and out["disparity_unit"] == "deg"
    assert (tmp_path / "world_head_control.png").stat().st_size > 1000


@pytest.mark.parametrize("args", [["--world", "attic"], ["--world", "head_natural",
                                                          "--fixations", "0"]])
def test_world_stats_cli_bad_input(tmp_path, args):
    out = tmp_path / "stats"
    cmd = [sys.executable, "-m", "sim_head.world_stats", *args, "--out", str(out)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "expected" in proc.stderr
    assert proc.stdout == "" and not out.exists()


def test_make_rig_world():
    from aec_nodes.rigs import make_rig

    rig = make_rig("pairs", seed=0, world="pairs_natural", n_train=1, n_test=1)
    assert isinstance(rig.source.config.scene, RoomConfig)
    assert rig.source.bank.sources == ("photo_crops", "dead_leaves", "low_texture")
    with pytest.raises(ValueError, match="expected a world name"):
        make_rig("head", world="attic")
    with pytest.raises(ValueError, match="expected a world for env 'synthetic'"):
        make_rig("synthetic", world="head_natural")
    with pytest.raises(ValueError, match=r"expected either world 'pairs_natural' or the keywords"):
        make_rig("pairs", world="pairs_natural", bank=TextureBank())


def test_natural_pairs_test_fixations_hold_no_depth_edge_unless_asked():
    """pairs_natural's Fig. 5 test draws fixations without a depth edge in the fine window; a
    caller's own limit, or inf (any fixation, the paper's protocol), replaces the world's."""
    from aec_nodes.rigs import make_rig

    def test_windows(rig, n=40):
        rng = np.random.default_rng(1)
        pair = rig.source.render("test", 0)
        half = rig.config.test_window // 2
        steps = []
        for _ in range(n):
            fx, fy = rig._random_fixation(rng, pair, (-4, 4), relative=True)
            win = pair.disparity[fy - half:fy - half + rig.config.test_window,
                                 fx - half:fx - half + rig.config.test_window]
            steps.append(max(np.abs(np.diff(win, axis=0)).max(),
                             np.abs(np.diff(win, axis=1)).max()))
        return np.array(steps)

    natural = make_rig("pairs", seed=0, world="pairs_natural", n_train=1, n_test=1)
    assert natural.config.test_max_disparity_step == 1.0
    assert np.all(test_windows(natural) <= 1.0)
    anywhere = make_rig("pairs", seed=0, world="pairs_natural", n_train=1, n_test=1,
                        test_max_disparity_step=math.inf)
    assert anywhere.config.test_max_disparity_step is None
    # 42 % of random fixations of the natural pairs hold a depth edge: some of 40 must
    assert np.any(test_windows(anywhere) > 1.0)
    assert make_rig("pairs", seed=0, world="pairs_natural", n_train=1, n_test=1,
                    test_max_disparity_step=3.0).config.test_max_disparity_step == 3.0
    control = make_rig("pairs", seed=0, world="pairs_control", n_train=1, n_test=1)
    assert control.config.test_max_disparity_step is None


def test_bench_learning_unknown_world_exits_2(capsys):
    from aec_nodes.bench_learning import main

    with pytest.raises(SystemExit) as err:
        main(["--env", "head", "--world", "pairs_natural", "--frames", "1"])
    assert err.value.code == 2
    assert "expected a world for env 'head'" in capsys.readouterr().err



@pytest.mark.parametrize(("args", "reason"), [
    (["--env", "head", "--test-max-step", "1"], "--test-max-step needs --env pairs"),
    (["--env", "pairs", "--test-max-step", "-1"], "expected --test-max-step >= 0"),
    (["--env", "pairs", "--test-max-step", "nan"], "expected --test-max-step >= 0"),
])
def test_bench_learning_bad_test_step_exits_2(capsys, args, reason):
    from aec_nodes.bench_learning import main

    with pytest.raises(SystemExit) as err:
        main([*args, "--frames", "1"])
    assert err.value.code == 2
    assert reason in capsys.readouterr().err


def test_fig5_test_planes_of_the_natural_head_carry_no_low_texture():
    """The natural world's test planes draw photographs and dead leaves only; a bank of every
    source draws from all of them, with the old draws (rng.integers over the whole split)."""
    kw = get_world("head_natural").rig_kwargs() | {"test_textures_per_condition": 1}
    natural = HeadSimulator(HeadConfig(**kw), seed=0)
    names = natural.bank.names("test")
    used = {names[s.condition["texture"]] for s in natural.test_conditions(np.random.default_rng(4))}
    assert used and not any(n.startswith("low_texture/") for n in used)
    assert any(n.startswith("photo_crops/") for n in used)
    kw.pop("test_texture_sources")
    every = HeadSimulator(HeadConfig(**kw), seed=0)
    rng = np.random.default_rng(4)
    expected = [int(rng.integers(len(names))) for _ in range(42)]
    got = [s.condition["texture"] for s in every.test_conditions(np.random.default_rng(4))]
    assert got == expected
    with pytest.raises(ValueError, match="test_texture_sources"):
        HeadConfig(texture_sources=("procedural",), test_texture_sources=("dead_leaves",))
    natural.close()
    every.close()
