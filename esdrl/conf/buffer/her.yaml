# Hindsight relabelling (TorchRL HERReplayBuffer): 80 % of each sampled batch gets a goal the block reached later
# in the same episode ("future", k = 4 in the HER paper's terms). |D| = 1e6 transitions as the paper.
defaults:
  - buffer_schema
  - _self_
size: 1000000
storage: tensor
her_ratio: 0.8
her_strategy: future
