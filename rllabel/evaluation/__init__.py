"""Evaluation: recording methods on scenes, the paper's metrics over them, tables, reports and heat maps.

Importing it imports ``rllabel.baselines``, which registers the residual variant's base policy, so that
evaluating a residual checkpoint or look-ahead method finds it (the task itself never imports baselines).
"""

import rllabel.baselines  # noqa: F401
