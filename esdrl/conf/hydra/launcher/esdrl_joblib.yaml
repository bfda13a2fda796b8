# Local parallel sweep (the default of `esdrl -m` when the `sweep` extra is installed): one process per job.
# Each job sets its own torch/numba threads from `threads`; keep n_jobs x threads <= the machine's cores.
defaults:
  - joblib
  - _self_
n_jobs: -1        # -1: one job per CPU core; hydra.launcher.n_jobs=K runs K at a time
prefer: processes
verbose: 0
