"""Batches of runs: `caepso train`, `test`, `paper` and `sweep` build on these modules.

  runs        one run of a batch (RunTask, run_task, RunNotFinished) and the checks of a saved run
  experiment  batches of runs: run directories, config keys, resume, training and testing
  executor    where a batch's runs run: a local pool (--jobs) or a Dask cluster (--scheduler)
  learning    the training of the learned knowledge (fitted on the training worlds)
  paper       the paper's protocol end to end, and its report
  sweep       parameter grids -> sweep.md, sweep.csv, figures

Each run goes to one of the engines (launch_scripts.engines).
"""
