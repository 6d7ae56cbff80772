"""Quantitative (robustness) semantics of STL: numeric kernels and, later, formula compilation.

:mod:`stlc.robustness.kernels` holds the batched, window-length-independent kernels (sliding
min/max, until/since, next/prev and their smooth variants) whose semantics match RTAMT 0.4.10's
offline discrete-time monitor; ``docs/semantics.md`` states every operator's formula.
"""
