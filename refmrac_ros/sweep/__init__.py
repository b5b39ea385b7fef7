"""Sweeps (issue #15): Monte Carlo and parameter studies over many offline runs, on a local pool or Dask."""
