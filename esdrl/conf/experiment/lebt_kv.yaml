# The paper's "Solutions of the KV equations" figure for the nominal setting (scale multiplies every gradient).
defaults:
  - lebt_kv_schema
  - override /plant@_global_.plant: lebt
  - override /perturbation@_global_.perturbation: none
  - override /controller@_global_.controller: lebt
  - _self_
name: lebt_kv
scale: 1.0
