# Slurm sweep through submitit (the `slurm` extra): one array task per job, submitted from the login node.
# Set partition/account/time for your cluster, e.g.
#   esdrl -m hydra/launcher=esdrl_slurm hydra.launcher.partition=cpu hydra.launcher.timeout_min=240 ...
defaults:
  - submitit_slurm
  - _self_
partition: null         # null: the cluster's default partition
account: null
timeout_min: 120        # per job, minutes
cpus_per_task: ${threads}
gpus_per_node: 0
mem_gb: 8
array_parallelism: 64   # jobs running at once
