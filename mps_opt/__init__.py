"""mps_opt: tuned MPS (Moving Particle Semi-implicit) free-surface flow for machinery.

Data flows one way: config -> scene -> kernel -> metrics -> record -> store -> surrogate -> selection -> report."""

__version__ = "0.1.0"
SOLVER_VERSION = "mps-kernel-4"
"""Bumped whenever a kernel change can alter a run's metrics; part of every sweep record key. 3: max_velocity over
every step of the window, NaN metrics for diverged runs, splashed particles removed instead of ending the run.
4: Tanaka-Masunaga without the projection gain (a divergence source); run.seed realisations; detrended probe std."""
