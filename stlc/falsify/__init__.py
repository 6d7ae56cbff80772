"""Falsification: search the parameters of a closed-loop system for a violation of its spec.

The lead's falsification problem maps named inputs (control points, initial states, ...) to a box
in R^P; the optimisers in :mod:`stlc.falsify.optimizers` minimise robustness over that box, and
:mod:`stlc.falsify.executors` decides where the simulation batches run (in-process, local
processes or a Dask cluster) without changing any result.
"""
