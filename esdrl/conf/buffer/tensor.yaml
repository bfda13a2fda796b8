# Uniform replay in RAM (TorchRL LazyTensorStorage). The paper's |D| = 1e6 transitions.
defaults:
  - buffer_schema
  - _self_
size: 1000000
storage: tensor
