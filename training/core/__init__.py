"""What every job shares: the train step, the seeded model, checkpoints, the run directory and
its run-time plumbing, data-parallel helpers, the metrics log, datasets, resume and provenance.

:mod:`~training.core.step` (the one parameter update), :mod:`~training.core.model` (the
seeded model, its parameter average), :mod:`~training.core.heldout` (held-out metrics of a
model), :mod:`~training.core.checkpointing` (training-state checkpoints),
:mod:`~training.core.runtime` (device, generators, run directories, locks, signals, atomic
writes), :mod:`~training.core.distributed`, :mod:`~training.core.metrics_log`,
:mod:`~training.core.dataset` / :mod:`~training.core.dataset_writer` /
:mod:`~training.core.dataset_files` (recorded datasets), :mod:`~training.core.resume`,
:mod:`~training.core.provenance`, :mod:`~training.core.config` (what job configs share) and
:mod:`~training.core.checks` (what their checks share).
"""
