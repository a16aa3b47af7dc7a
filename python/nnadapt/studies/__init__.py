"""Studies on Dask: sweeps and Monte Carlo (study), tuning with Optuna (tune), their specs, reports and the Dask runner."""
