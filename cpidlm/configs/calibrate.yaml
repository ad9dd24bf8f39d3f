# python -m cpidlm.calibrate [data=<data config>] [split=train] [out=<file.json>]
#                            [per_driver=true] [search=batched|sequential] [...]
# Calibrate the IDM (DIRECT + SLSQP, or per driver the batched search) on one split of a
# data config, split exactly as train.py splits it, and save a JSON parameter file
# (cpidlm/calibrate.py; python -m cpidlm.physics.calibration runs the same command).
defaults:
  - paths: default
  - data: ngsim_i80_platoons
  - override hydra/job_logging: stdout
  - _self_

split: train            # train | val | test | all
mode: pairs             # pairs: each follower behind its recorded leader; platoon: in series
objective: speed        # speed | gap | mixed (cpidlm/physics/calibration_problem.py)
window: null            # window length, steps (null: whole trajectories)
max_units: null         # a random subset of this many trajectories (null: all)
per_driver: false       # one parameter set per driver instead of one for the split
search: batched         # per driver: batched (every driver at once) | sequential
direct_maxfun: null     # DIRECT's evaluation cap (default 1500); sequential searches only
slsqp_maxiter: null     # SLSQP's iteration cap (default 200); sequential searches only
out: outputs/calibration/idm_ngsim_train.json

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
