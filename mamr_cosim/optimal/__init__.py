"""Minimum-time parking: a lower bound, a realisable schedule and the SMC's time (issue 22).

The solver (CasADi with IPOPT) is an optional extra, imported only when a problem is
solved: ``import mamr_cosim.optimal`` works without it, and a solve without it raises
:class:`~mamr_cosim.errors.OptimalError` with the one line of :data:`problem.MISSING`.
See docs/optimal.md.
"""
