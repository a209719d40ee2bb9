"""The workflows on top of the agents: training, evaluation, calibration, the simulator's checks, the
report and the viewer, one package each, and ``reproduce``, which runs them all.

Floors, lowest first; a package imports only from its own floor and those below it (docs/design.md §1):

1. ``store``: file formats (atomic files, checkpoints, exports) and the world identity;
2. ``evaluation``: rollouts, episode outcomes and the ceiling, trained-policy loading, evaluate, statistics;
3. ``training``, ``calibration``, ``checks``, ``viewer``: each reads ``store`` and ``evaluation``, none
   the others;
4. ``report``: reads everything below (the training's ``--set`` overrides, the viewer's replay pages);
   ``tuning``: the studies of ``mudpit tune``, each trial a training scored by an evaluation;
5. ``reproduce``: trains the plan (``training``) and writes the report.
"""
