# python train.py [data=...] [model=...] [train=...] [experiment=...]
defaults:
  - paths: default
  - data: synthetic
  - model: lstm
  - train: default
  - _self_
  - experiment: null

seed: 0
# torch CPU threads: these small recurrent models run fastest on one (two threads
# contend, badly so when other processes share the cores); 0 keeps torch's default
threads: 1

hydra:
  run:
    dir: ${paths.runs}/${now:%Y-%m-%d_%H-%M-%S}_${data.name}_${model.name}
  sweep:
    dir: ${paths.root}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${data.name}_${model.name}
  job:
    chdir: false
