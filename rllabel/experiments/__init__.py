"""rllabel's research around the paper's task, kept apart from the core.

The core (every other subpackage) is the paper's task, its baselines, the authors' policies as a method,
the ML-Agents PPO recipe, evaluation, the viewer and the runtime; it never imports this package (a test
checks); the research variants' settings are a plain block of the core's training configuration
(:class:`rllabel.training.experiment.ExperimentConfig`, a recipe's ``[experiment]`` section).
Importing this package itself is cheap (it imports nothing). What lives here plugs into the core through its
registries when :mod:`rllabel.experiments.register` is imported, as the ``rllabel`` command does:

* ``lookahead``: the look-ahead planner (the rollout algorithm over the tuned force baseline), registered as
  the methods ``lookahead``, ``lookahead-oracle``, ``lookahead-wide``, ``lookahead-wide-oracle`` and
  ``lookahead-lean`` of ``rllabel eval --methods``;
* ``policy_lookahead``: the same planner over a trained policy, its critic at the horizon, registered as the
  methods ``lookahead-rl=CKPT`` and ``lookahead-rl-nocritic=CKPT``;
* ``distill``: DAgger distillation of that planner into the residual actor before PPO, registered as
  the pre-PPO step behind a recipe's ``[experiment] teacher_passes = N``.

Their measured results are in docs/experiments.md. (The residual variant's environment side still lives in
``rllabel.envs.world`` as a configuration field, off by default, its base policy registered by
``rllabel.baselines`` in ``rllabel.envs.residual``. The counterfactual advantages and the asymmetric critic were
retired, their ablations having shown no gain.)
"""
