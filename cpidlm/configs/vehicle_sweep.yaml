# python -m cpidlm.vehicle.slip_sweep [sweep.slip_limits=[0.3,0.5]] [sweep.tunings=[paper]]
#                                     [seeds=1] [manoeuvre.duration=10] [results_dir=null]
# The bounded wheel spin against the source paper's Table 7 (subset 3: Fiala plant,
# linear-tyre filter): the experiment of vehicle.yaml (environments A-D x subsets 1-4)
# with a drive torque above the front grip and traction control, once per slip bound of
# the traction control and filter tuning (the project's and the paper's Table 5).
# Everything else, and every key here, as in vehicle.yaml.
defaults:
  - vehicle
  - _self_

# 700 N m: 3.5 kN of traction at 0.2 m, 1.4 x the Fiala front peak (2.49 kN), so the front
# wheels spin until the traction control holds them at its slip bound (the bounded-spin
# study of docs/vehicle_estimation.md)
manoeuvre:
  torque_max: 700.0
  speed_gain: 300.0
  torque_min: -300.0
  traction_control:
    enabled: true

adaptive:
  enabled: false              # the plain EKFs only (the adaptive filter: vehicle.yaml)

sweep:
  slip_limits: [0.3, 0.4, 0.5, 0.7, 1.0]   # manoeuvre.traction_control.slip_limit, -
  tunings: [project, paper]                # filter.tuning of each run (vehicle.yaml)

results_dir: ${paths.root}/results/vehicle/slip_sweep   # small files to commit; null: run folder only

hydra:
  run:
    dir: ${paths.root}/outputs/vehicle_sweep/${now:%Y-%m-%d_%H-%M-%S}
