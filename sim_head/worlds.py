"""Named worlds: which scenes and textures a rig trains and is tested on.

A world names the keywords that build one rig's scenes: :class:`~sim_head.head.HeadConfig`
keywords for the head, :class:`~sim_head.pairs_dataset.TsukubaLikePairs` keywords (``config``,
a :class:`~sim_head.pairs_dataset.TsukubaLikeConfig`, and ``bank``) for the generated pairs.

``head_control``, ``pairs_control``
    The rigs' default layouts (no keywords): the head's background plane and five 0.6 m
    planes at 0.4-2 m with 1/f and scikit-image textures, the pairs' background and sixteen
    0.25 m planes (as before the named worlds, bit for bit; the head's planes started at
    0.5 m then).
``head_natural``, ``pairs_natural``
    A furnished room (:class:`~sim_head.scene.RoomConfig`: back wall, floor, side wall,
    table, 3-6 objects) textured with photograph crops, dead leaves and low-texture surfaces
    (:mod:`sim_head.textures`), so that weakly textured regions sit beside textured ones as in
    the paper's scenes. The pairs' cameras look down into the room by 12 deg (the room is
    turned, the cameras stay parallel) and their textures have one texel per pixel of the
    pairs' 512 px focal length. ``pairs_natural`` tests vergence (Fig. 5) at fixations whose
    fine window holds no depth edge (``World.test``; slanted floors and tables pass): at an edge
    the window-based reward has no single right answer.

``python -m sim_head.world_stats --world NAME`` measures a world (window entropies, one-surface
windows, disparity range).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["NATURAL_SOURCES", "NO_DEPTH_EDGE_STEP_PX", "WORLDS", "World", "get_world", "world_names"]

ENVS = ("head", "pairs")
#: px of true disparity between neighbouring pixels of the fine window above which the window
#: holds a depth edge (``StereoPairConfig.test_max_disparity_step``)
NO_DEPTH_EDGE_STEP_PX = 1.0
NATURAL_SOURCES = ("photo_crops", "dead_leaves", "low_texture")


@dataclass(frozen=True)
class World:
    """A named world of one rig.

    Attributes
    ----------
    name : str
    env : "head" or "pairs", the rig it is for.
    description : str
    build : callable returning the rig keywords (a fresh dict, and fresh objects, per call).
    test : the world's Fig. 5 test fixations, as ``StereoPairConfig`` keywords (pairs only;
        empty = the paper's protocol, any fixation).
    """

    name: str
    env: str
    description: str
    build: Callable[[], dict[str, Any]]
    test: Mapping[str, float] = field(default_factory=dict)

    def rig_kwargs(self) -> dict[str, Any]:
        """``HeadConfig`` keywords (head) or ``TsukubaLikePairs`` keywords (pairs)."""
        return self.build()


def _head_natural() -> dict[str, Any]:
    from sim_head.scene import RoomConfig

    # the Fig. 5 test planes carry photographs and dead leaves, never a low-texture wall
    return {"scene": RoomConfig(), "texture_sources": NATURAL_SOURCES,
            "test_texture_sources": ("photo_crops", "dead_leaves")}


def _pairs_natural() -> dict[str, Any]:
    from sim_head.pairs_dataset import TsukubaLikeConfig
    from sim_head.scene import RoomConfig
    from sim_head.textures import TextureBank

    focal = TsukubaLikeConfig().focal_px
    config = TsukubaLikeConfig(scene=RoomConfig(focal_texels=focal, pitch_deg=12.0))
    return {"config": config, "bank": TextureBank(NATURAL_SOURCES)}


WORLDS: dict[str, World] = {
    w.name: w
    for w in (
        World("head_natural", "head", "a furnished room, natural textures", _head_natural),
        # at a depth edge in the fine window the window-based reward has no single right
        # vergence (its optimum is 7.3 px RMSE over any fixation, 0.73 px without edges)
        World("pairs_natural", "pairs", "a furnished room, natural textures", _pairs_natural,
              test={"test_max_disparity_step": NO_DEPTH_EDGE_STEP_PX}),
        World("head_control", "head", "background + five 0.6 m planes (default)", dict),
        World("pairs_control", "pairs", "background + sixteen 0.25 m planes (default)", dict),
    )
}


def world_names(env: str | None = None) -> tuple[str, ...]:
    """The registered world names (of one rig, if given)."""
    return tuple(n for n, w in WORLDS.items() if env is None or w.env == env)


def get_world(name: str, env: str | None = None) -> World:
    """The world ``name``; with ``env``, it must be a world of that rig.

    Raises
    ------
    ValueError
        For an unknown name, or a world of another rig.
    """
    world = WORLDS.get(name)
    if world is None:
        msg = f"expected a world name from {world_names()}, got {name!r}"
        raise ValueError(msg)
    if env is not None and world.env != env:
        msg = (
            f"expected a world for env {env!r} {world_names(env)}, got {name!r} "
            f"(a {world.env} world)"
        )
        raise ValueError(msg)
    return world
