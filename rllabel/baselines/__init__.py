"""Placement baselines: no management, the authors' Force baseline and rllabel's tuned force method.

Importing this package also registers the tuned force baseline as the residual variant's base policy
(``rllabel.envs.residual``): the task cannot import its baselines, so they plug themselves in.
"""

from __future__ import annotations

from rllabel.envs.residual import register_residual_base


def _tuned_force(config):
    """The tuned force baseline of ``config.residual_force``'s data set ('nba' or 'stu')."""
    from rllabel.baselines.force import TUNED, ForceBaseline

    return ForceBaseline(config, TUNED[config.residual_force])


register_residual_base(_tuned_force)
