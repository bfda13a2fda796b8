# esdrl main config. Every group below has its options in conf/<group>/; an experiment preset selects the rest.
defaults:
  - config_schema   # types the root keys below (esdrl.config.RootConf); unknown root keys are rejected
  - plant: scalar
  - perturbation: control_direction
  - controller: scalar
  - agent: ddpg_scalar
  - buffer: tensor
  - logging: csv
  - experiment: paper   # the whole paper; experiment=<study> runs one study
  - _self_

threads: 1       # torch intra-op and numba threads of this job: 1 is fastest for small networks on 2 shared cores
resume: false    # continue training from the run folder's last checkpoint (an error if it has none)
progress: true   # progress bars

hydra:
  run:
    dir: outputs/${experiment.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${experiment.name}/${now:%Y-%m-%d_%H-%M-%S}
    # job number + a hash of the job's overrides (all of them in the job's .hydra/overrides.yaml): a fixed-length
    # name, however many overrides a sweep has (the override string itself can pass the 255-byte name limit)
    subdir: ${hydra.job.num}_${short_hash:${hydra.job.override_dirname}}
  job:
    chdir: false
    config:
      override_dirname:
        # keys that do not change a job's result: a resumed multirun (resume=true, same hydra.sweep.dir) finds
        # the folders of the first launch
        exclude_keys: [resume, progress, threads]
