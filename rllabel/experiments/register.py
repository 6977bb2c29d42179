"""Plug the experiments into the core's registries: importing this module registers the look-ahead planners as
``rllabel eval`` methods (those over a learned policy take its file: ``lookahead-rl=CKPT``) and the distillation as a pre-PPO step (heavy: torch, MuJoCo; the ``rllabel`` command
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
    from rllabel.experiments.policy_lookahead import POLICY_LOOKAHEAD_METHODS, PolicyLookahead

    for name, kwargs in POLICY_LOOKAHEAD_METHODS.items():
        if name not in EXTRA_METHODS:
            register_method(name, lambda config, prof, dataset_name, checkpoint, n=name, kw=kwargs:
                            PolicyLookahead(checkpoint, config, dataset_name, lookahead_config("lookahead-lean"),
                                            name=n, **kw), checkpoint=True)
    PRE_PPO_HOOKS.setdefault("distill", run_distillation)


_register()
