"""Constrained average-cost designs: basic optima, exact multipliers, duality
certificates (:mod:`secopt.solvers.average.cmdp.certify`)."""
