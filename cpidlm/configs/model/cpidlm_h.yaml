# CPIDLM with the data branch's highway (cpidlm/nn/highway.py) and a gate that may give
# the data branch the whole command (k_max 1.0), the runs' name when these were chosen on
# the peer split's validation platoons (docs/model_choices.md, "CPIDLM's data branch").
# Since then they are CPIDLM's defaults (cpidlm/configs/model/cpidlm.yaml): cpidlm_h is the
# same model under that name, so the commands of those runs still run.
defaults:
  - cpidlm
  - _self_

name: cpidlm_h
