# wandb in offline mode: no network, no account; sync later with `wandb sync <run>/wandb/offline-run-*`.
defaults:
  - logging_schema
  - _self_
backend: wandb
project: esdrl
