# Local sweep through submitit (the `slurm` extra): each job in its own process, logs under the sweep dir's
# .submitit/ folder; the same job description as esdrl_slurm without a cluster.
defaults:
  - submitit_local
  - _self_
timeout_min: 60
cpus_per_task: ${threads}
gpus_per_node: 0
mem_gb: 4
