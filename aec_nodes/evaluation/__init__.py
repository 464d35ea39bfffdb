"""Offline evaluation of recorded runs into the paper's figures (no rclpy, plots kept apart).

- :mod:`aec_nodes.evaluation.offline`: bag + checkpoints -> arrays and dicts (one function per
  figure's numbers); numpy/scipy only.
- :mod:`aec_nodes.evaluation.figures`: one matplotlib (Agg, imported lazily) function per figure.
- :mod:`aec_nodes.evaluation.report`: the per-run Markdown report and the comparison across runs.
- :mod:`aec_nodes.evaluation.fig4`: the saliency figures (LBAIM time, Fig. 4's CC curve).
- the pictures (anaglyph, saliency colour image) are :mod:`aec_nodes.visual`, shared with the
  visualizer node and the Foxglove bridge.

Command line: ``python -m aec_nodes.evaluation <bag-or-run-dir> [--out DIR]`` and
``python -m aec_nodes.evaluation compare <run>... --out DIR`` (entry point ``aec-evaluate``).
"""
