# python -m cpidlm.energy.compare [data=<data config>] [models.cpidlm.run=<run folder>]
# Energy of recorded versus simulated follower speed profiles (Wilhelem et al. 2017):
# every model drives each pair's follower behind the recorded leader (closed loop, whole
# recording after the warm-up); road-load energy and SUMO's estimates of both profiles.
defaults:
  - paths: default
  - data: ngsim_i80_pairs
  - categories: ngsim        # thresholds of the soft / aggressive driver comparison
  - road_load@vehicle: passenger_car   # cpidlm/configs/road_load/: the vehicle of the road-load model
  - _self_

threads: 1
split: test
warmup: 50      # recorded steps before the model drives (>= history)
history: 50     # P, the history a window model reads
horizon: 50     # steps per forward pass of simulate_closed_loop (<= what a model emits)

sumo:
  enabled: true
  # Energy/unknown: SUMO's electric-vehicle road-load model with the vehicle above (a
  # cross-check of the implementation); HBEFA4 petrol car: fuel mass x heating value
  emission_classes: [Energy/unknown, HBEFA4/PC_petrol_Euro-6d]
  fuel_lhv_j_per_kg: 43.4e6

# driver models: kind run (a train.py run folder; auto = newest run of that model on this
# data under paths.runs; null = skip) or kind identify (set up on the training split here).
# PrARX is identified by its simulation error (model=prarx_se): least squares alone gives
# closed-loop models that diverge (docs/model_choices.md, "PrARX identified by its
# simulation error")
models:
  prarx_se: {kind: identify, model: prarx_se}
  idm: {kind: run, model: idm, run: auto}
  cpidlm: {kind: run, model: cpidlm, run: auto}
# PrARX identified on each driver's own whole recording and driven over all of it (in
# sample); min_speed > 0 leaves slower samples out of the identification data only
personal_prarx:
  enabled: true
  model: prarx_se
  min_speed: 0.0           # m/s; 0: every sample
  min_segment: 100         # samples, the shortest stretch identified on with min_speed > 0
# the PrARX paper's protocol (in sample): each driver's model identified on the stretches
# of its recording at min_speed or faster (the paper leaves speeds below 5 m/s out of its
# identification data) and driven over those stretches, each from its own recorded start;
# the energies of a driver's stretches summed (table paper_protocol, with the leader's)
paper_protocol:
  enabled: true
  model: prarx_se
  min_speed: 5.0           # m/s
  min_segment: 150         # samples: 5 s of warm-up, at least 10 s driven
# the leader's own recorded profile as the follower's: the baseline every model must beat
# (the "lead vehicle" column of the paper's Table V)
baseline_leader: true
# do the models rank the drivers' energy as the recordings do? Spearman's rho of the
# energy factors (follower over leader energy), behind their own and behind common leaders
# (cpidlm/energy/ranking.py), with a permutation p-value
ranking:
  enabled: true
  permutations: 10000
driver_comparison:
  enabled: true            # paper Fig. 15 / Tables VI-VII
  model: prarx_se
  soft: defensive
  aggressive: aggressive

hydra:
  run:
    dir: ${paths.root}/outputs/energy/${now:%Y-%m-%d_%H-%M-%S}_${data.name}
  job:
    chdir: false
