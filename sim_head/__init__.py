"""Simulated iCub-like stereo head: scenes, eye kinematics, stereo rendering, ground truth.

Importing the package registers the Gymnasium environments ``sim_head/Head-v0`` and
``sim_head/StereoPairs-v0`` (their modules load only when ``gymnasium.make`` is called).
"""

import gymnasium

gymnasium.register(id="sim_head/Head-v0", entry_point="sim_head.head_env:HeadEnv")
gymnasium.register(id="sim_head/StereoPairs-v0", entry_point="sim_head.stereo_pairs:StereoPairEnv")
