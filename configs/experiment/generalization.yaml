# @package _global_
# Generalization (CPIDLM paper Fig. 15, docs/protocol.md): models trained on NGSIM I-80 platoons
# (experiment=table2, in multirun/table2/<model>_seed<seed>) are fine-tuned on 50 % or
# 100 % of the training period of OpenACC's human-driven runs and tested on their test
# period. The 0 % row needs no training: evaluate the NGSIM runs with data=openacc_human.
#   python train.py -m experiment=generalization                 # all models, 50 and 100 %
#   python train.py -m experiment=generalization model=cpidlm data.train_fraction=0.5
defaults:
  - paper
  - override /data: openacc_human

train:
  init_from: ${paths.root}/multirun/table2/${model.name}_seed${seed}
  epochs: 3
  lr: 1.0e-3          # fine-tuning: half the learning rate of training from scratch
  train_stride: 10    # 6.7k of the 66.9k stride-1 windows of the 100 % training period
  patience: 2

hydra:
  sweep:
    dir: ${paths.root}/multirun/generalization
    subdir: ${model.name}_f${data.train_fraction}_seed${seed}
  sweeper:
    params:
      model: cpidlm,lstm,lnn,transformer,idm,pl_idm,pt_idm,pn_idm,pil_idm,pit_idm,cpl_idm,cpt_idm,cpl_idm_r,cpl_idm_p,cpidlm_t,cpidlm_l,cpidlm_a
      data.train_fraction: 0.5,1.0
      seed: "0"
