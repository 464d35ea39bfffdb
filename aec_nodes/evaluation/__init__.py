"""Offline evaluation of recorded runs into the paper's figures (no rclpy, plots kept apart).

- :mod:`aec_nodes.evaluation.offline`: bag + checkpoints -> arrays and dicts (one function per
  figure's numbers); numpy/scipy only.
- :mod:`aec_nodes.evaluation.figures`: one matplotlib (Agg, imported lazily) function per figure.
- :mod:`aec_nodes.evaluation.report`: the per-run Markdown report and the comparison across runs.
- :mod:`aec_nodes.evaluation.visual`: anaglyph and saliency colour images (numpy + OpenCV), shared
  by the visualizer node, the Foxglove bridge and the report.

Command line: ``python -m aec_nodes.evaluation <bag-or-run-dir> [--out DIR]`` and
``python -m aec_nodes.evaluation compare <run>... --out DIR`` (entry point ``aec-evaluate``).
"""
