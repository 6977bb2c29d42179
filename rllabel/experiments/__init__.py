"""rllabel's research around the paper's task, kept apart from the core.

The core (every other subpackage) is the paper's task, its baselines, the authors' policies as a method,
the ML-Agents PPO recipe, evaluation, the viewer and the runtime; it never imports this package (a test
checks). What lives here plugs into the core through its registries when this package is imported, as the
``rllabel`` command does:

* ``lookahead``: the look-ahead planner (the rollout algorithm over the tuned force baseline), registered as
  the methods ``lookahead``, ``lookahead-oracle``, ``lookahead-wide``, ``lookahead-wide-oracle`` and
  ``lookahead-lean`` of ``rllabel eval --methods``;
* ``distill``: DAgger distillation of that planner into the residual actor before PPO, registered as
  the pre-PPO step behind ``rllabel train --teacher-passes N``.

Their measured results are in docs/experiments.md. (The residual variant still lives in ``rllabel.envs.world``
as a configuration field, off by default, its base policy registered by ``rllabel.baselines`` in
``rllabel.envs.residual``. The counterfactual advantages and the asymmetric critic were retired, their
ablations having shown no gain.)
"""

from __future__ import annotations

from rllabel.evaluation.harness import EXTRA_METHODS, register_method
from rllabel.training.ppo import PRE_PPO_HOOKS


def _register() -> None:
    from rllabel.experiments.distill import run_distillation
    from rllabel.experiments.lookahead import LOOKAHEAD_METHODS, LookaheadPolicy, lookahead_config

    for name in LOOKAHEAD_METHODS:
        if name not in EXTRA_METHODS:
            register_method(name, lambda config, prof, dataset_name, n=name:
                            LookaheadPolicy(prof.key, lookahead_config(n), n))
    PRE_PPO_HOOKS.setdefault("distill", run_distillation)


_register()
