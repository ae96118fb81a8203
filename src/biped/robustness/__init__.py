"""The robustness suite: every controller on one fixed, seeded grid of conditions (pushes, slopes, stairs, a rough
floor, low friction, a payload, weak motors), scored by survival, distance, speed and cost of transport.

:mod:`~biped.robustness.conditions` defines the grid, :mod:`~biped.robustness.runner` runs it on all cores,
:mod:`~biped.robustness.report` writes the table, the heat map and the breaking levels; ``biped robustness`` is the
command (``docs/ROBUSTNESS.md``).
"""
