"""Plug the experiments into the core's registries: importing this module registers the look-ahead planners as
``rllabel eval`` methods and the distillation as a pre-PPO step (heavy: torch, MuJoCo; the ``rllabel`` command
imports it only for the commands that need it)."""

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
