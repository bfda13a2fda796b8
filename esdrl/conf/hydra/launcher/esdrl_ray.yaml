# Ray sweep (the `ray` extra): ray.init() starts a local cluster by default; set hydra.launcher.ray.init.address
# (e.g. auto, or ray://head:10001) to submit to an existing one. Each job reserves `threads` CPUs.
defaults:
  - ray
  - _self_
ray:
  init:
    address: null
  remote:
    num_cpus: ${threads}
    num_gpus: 0
