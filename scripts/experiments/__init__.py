"""The paper's experiments (Almeida & Karayiannidis, IROS 2017, section VI)
run against the compliant_pivot node and the mock PR2 through real DDS.

- ``experiments.protocol``: the experiment definitions, the processes (node,
  mock) and the rclpy client that runs one goal and records it;
- ``experiments.analysis``: pure numpy: the metrics of one run (final
  estimate and task errors against ground truth, time to converge), the
  per-experiment summary and the Markdown table.

Used by scripts/run_experiments.py, scripts/plot_experiments.py and
tests/python/test_experiments.py.
"""
