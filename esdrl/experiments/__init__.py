"""The paper's studies, one module each, and nothing else: each has ``run(cfg, run_dir, settings)`` and, where it
builds anything costly, ``preflight(cfg, settings)``. They import the shared kit (:mod:`esdrl.harness`) and below,
never each other; :mod:`esdrl.config.studies` is the table that names them."""
