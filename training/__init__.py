"""Training, evaluation and monitoring: joins ``envs`` and ``identifier``; the only Rerun user.

* ``training.cli`` — the ``swarmgraph`` command: ``JOBS``, the table of jobs; every job starts
  in ``training/<job>/run.py`` with its config beside it (``training/<job>/config.py``):
  ``online`` (``swarmgraph train``), ``offline``, ``record``, ``gaussian``, ``motion``,
  ``evaluation`` (``swarmgraph evaluate``) and ``monitor``;
* ``training.windows`` — the one road for windows: episode draws, window sources, collection;
* ``training.core`` — what the jobs share: the train step, the seeded model, checkpoints,
  run directories, data parallelism, the metrics log, datasets, resume, provenance;
* ``training.viewer`` — the Rerun views (imported lazily by the jobs);
* ``training.rl`` — helpers for RL code (the SB3 vector env, the PPO recipe).
"""
