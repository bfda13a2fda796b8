# Uniform replay in RAM for the LEBT on CPU: 2e5 transitions (the paper's 1e6 at a 4x100 profile would be 3.2 GB
# preallocated and written into every checkpoint; the shipped run collects ~4e5, so the buffer holds its last half).
defaults:
  - buffer_schema
  - _self_
size: 200000
storage: tensor
