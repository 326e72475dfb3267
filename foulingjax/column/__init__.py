"""Packed-bed columns at the continuum level: a one-dimensional advection-dispersion
solver with any number of colloid states (:mod:`foulingjax.column.solver`), its analytic
checks (:mod:`foulingjax.column.analytic`), the conventional kinetic structures and the
physical model whose rates come from the pore-scale physics
(:mod:`foulingjax.column.models`), and the breakthrough-elution curves and retention
profiles of the Johnson-lab columns (:mod:`foulingjax.column.curves`)."""

from .solver import (ColumnGrid, ColumnSolution, ColumnSystem, make_grid, segment_integrals,  # noqa: F401
                     solve_mol, solve_split)
