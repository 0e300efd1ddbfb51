"""Reinforcement learning with implicit human feedback (issue 4).

- :mod:`rl.settings` -- typed settings of the agent, the observer, the shaping and a run;
- :mod:`rl.bdqn` -- Bayesian DQN; :mod:`rl.networks`, :mod:`rl.buffers` -- its parts,
  batched over runs;
- :mod:`rl.envs` -- observation encodings (one-hot, normalised, pixels);
- :mod:`rl.feedback` -- who labels the agent's actions (none, flip oracle, simulated
  subject, stored session);
- :mod:`rl.shaping` -- full access, robust reward shaping (Algorithm 2), simple, ablations;
- :mod:`rl.experiment` -- ``train(settings) -> Result``;
- :mod:`rl.sweep` -- many experiments over processes; :mod:`rl.reproduce` and
  :mod:`rl.report` -- ``errp reproduce``; :mod:`rl.cli` -- ``errp rl``.

Nothing heavy is imported here, so ``import rl`` is instant (torch loads with
:mod:`rl.experiment`).
"""

__all__: list[str] = []
