"""Every rig make_rig builds is a StereoRig, and the protocol rejects what lacks its methods."""

from __future__ import annotations

import pytest

from aec_nodes.rigs import make_rig
from aec_nodes.stereo_rig import StereoRig


@pytest.mark.parametrize("env, kwargs", [
    ("synthetic", {}),
    ("pairs", {"n_train": 1, "n_test": 1}),
    ("head", {}),
])
def test_every_rig_is_a_stereo_rig(env, kwargs):
    rig = make_rig(env, seed=0, **kwargs)
    try:
        assert isinstance(rig, StereoRig)
        assert rig.vergence_unit in ("deg", "px") and len(rig.vergence_actions) == 11
    finally:
        getattr(rig, "close", lambda: None)()


def test_an_object_without_the_methods_is_not_a_stereo_rig():
    class Half:
        vergence_actions = (0.0,)
        vergence_unit = "px"

        def render(self):
            return None

    assert not isinstance(Half(), StereoRig)
