"""Offline evaluation of recorded runs into the paper's figures (no rclpy, plots kept apart).

- :mod:`aec_nodes.evaluation.offline`: bag + checkpoints -> arrays and dicts (one function per
  figure's numbers); numpy/scipy only. Its parts: :mod:`~aec_nodes.evaluation.config` (settings,
  error), :mod:`~aec_nodes.evaluation.streams` (a bag -> per-frame arrays),
  :mod:`~aec_nodes.evaluation.metrics` (the measures), :mod:`~aec_nodes.evaluation.run_layout`
  (a run folder's bag and checkpoints), :mod:`~aec_nodes.evaluation.figure_data` (the figures
  from the streams) and :mod:`~aec_nodes.evaluation.checkpoint_figures` (Figs. 4-6, from the
  checkpoints).
- :mod:`aec_nodes.evaluation.figures`: one matplotlib (Agg, imported lazily) function per figure.
- :mod:`aec_nodes.evaluation.report`: the per-run Markdown report and the comparison across runs.
- :mod:`aec_nodes.evaluation.fig4`: the saliency figures (LBAIM time, Fig. 4's CC curve).
- the pictures (anaglyph, saliency colour image) are :mod:`aec_nodes.visual`, shared with the
  visualizer node and the Foxglove bridge.

Command line: ``python -m aec_nodes.evaluation <bag-or-run-dir> [--out DIR]`` and
``python -m aec_nodes.evaluation compare <run>... --out DIR`` (entry point ``aec-evaluate``).
"""
