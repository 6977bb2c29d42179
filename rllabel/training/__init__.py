"""Training: PPO with the authors' recipe, the warm start, and their configuration.

Importing it imports ``rllabel.baselines``, which registers the residual variant's base policy, so that a
residual training run finds it (the task itself never imports baselines).
"""

import rllabel.baselines  # noqa: F401
