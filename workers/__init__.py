"""workers: what one experiment runs, as a stream of trial records.

Modules (import what you need; importing this package loads nothing heavy):

- ``workers.spec``: ``ExperimentSpec`` (validated description of one experiment).
- ``workers.experiment``: ``run_experiment`` (generator of ``TrialRecord``),
  ``replay_trial`` (the noise retest), ``describe`` (provenance), ``ExperimentContext``.
- ``workers.records``: ``TrialRecord``, ``ReplayResult``.
- ``workers.checkpoint``: exact, deterministic controller checkpoints.
- ``workers.cpg``: the CPG network (reference generator).
- ``workers.controllers``: ``open_loop``, ``imc_vanilla``, ``imc_reservoir``.
- ``workers.learners``: GP-UCB ``bo`` and the ``random`` baseline.
- ``workers.seeding``: every random stream, derived from the experiment's seed.
"""
