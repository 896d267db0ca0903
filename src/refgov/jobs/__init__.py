"""What the command line runs: scenario runs, the demo report, journaled batches, envelope
sweeps, verification campaigns, the robustness study, the comparisons, plant validation and
figures.

May import every layer below it (base, io, core, quadrotor, export, flight); only
:mod:`refgov.cli` imports it.
"""
