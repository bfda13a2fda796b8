# Uniform replay on disk (TorchRL LazyMemmapStorage, files under <run>/train/.../replay).
defaults:
  - buffer_schema
  - _self_
size: 1000000
storage: memmap
