# python export.py [run=<run folder>|latest] [export.source=model|ekf|calibration]
#                  [export.split=test] [dataset=<data config>] (cpidlm/export/command.py)
defaults:
  - paths: default
  - override hydra/job_logging: stdout   # log to the terminal; the export has its own folder
  - _self_

run: latest      # the run whose model emits the parameters (source=model, calibration)
threads: 1       # torch CPU threads (0: torch's default)
# a data config name (its split is then used) instead of the run's own data and saved
# split; required for source=ekf. (Not `data`: that is train.py's config group.)
dataset: null

export:
  # model: the parameters the run's model emits at the first predicted step of each window
  #        (cpidlm, *_idm; a run of `idm` gives its calibrated global parameters)
  # ekf: the constrained EKF (cpidlm/estimation/ekf.py) over each driver's recording
  # calibration: a parameter file of `python -m cpidlm.calibrate`
  source: model
  split: test
  stride: 10                 # steps between rows (10 = one row per second)
  calibration_file: null     # source=calibration
  missing_drivers: error     # source=calibration per driver: error | skip drivers without parameters
  out_dir: null              # default <run>/export/<data>-<source>-<split>, or outputs/export/<data>-<source>-<split>
  ekf:                       # source=ekf: observation interval (s) and EKFConfig fields
    interval: 0.5
  sumo:
    settings:                # cpidlm/export/sumo/settings.py::SumoSettings
      step_length: 0.1       # s; also the vTypes' IDM `stepping` (one internal step per step)
      max_speed: 55.0        # vType maxSpeed (physical cap), m/s; v0 goes to desiredMaxSpeed
      lane_speed: 60.0       # speed limit of the check's road, m/s (above every v0)
      emergency_decel: 9.0   # vType emergencyDecel, m/s^2 (our IDM's braking floor)
      collision_min_gap_factor: 0.0
      vclass: passenger
      n_fitted: 100          # vTypes sampled into the fitted vTypeDistribution
      seed: 0
      ballistic: true        # the check's position update (--step-method.ballistic), as our rollout
      # driver response time tau (s, models with a response lag): action_step = vType
      # actionStepLength of equal mean delay (round(2/alpha - 1) steps, alpha = 1 - exp(-dt/tau))
      # plus <param key="cpidlm.tau_response">; param = the param only
      # (cpidlm/export/sumo/response.py)
      response: action_step
      verbose: false         # true: TraCI's connection retries and SUMO's stdout on the terminal
    load_check: true         # let SUMO load drivers.rou.xml and report warnings (needs SUMO)
    check:
      enabled: false         # drive recorded platoons in SUMO with the vTypes, compare with our rollout
      platoons: 5

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
