# python -m cpidlm.vehicle.experiment [environments=[A,C]] [subsets=[1,3]] [seeds=1]
#                                     [manoeuvre.duration=10] [adaptive.enabled=false]
#                                     [filter.tuning=paper]
# Vehicle state estimation with an EKF on the non-linear 5-DOF bicycle model: the
# experiment of the source paper (environments A-D x tyre subsets 1-4, Tables 6-7,
# Fig. 2) and an adaptive filter that identifies the tyre on the mismatched subset 3.
# Units are SI throughout (m, s, kg, N, rad); variances in units squared.
defaults:
  - paths: default
  - _self_

threads: 1
seed: 0
seeds: 3                      # Monte-Carlo repetitions of every cell (noise draws)
environments: [A, B, C, D]    # A/B rear steer, C/D none; A/C direct, B/D indirect
subsets: [1, 2, 3, 4]         # plant/filter tyre: 1 lin/lin, 2 Fiala/Fiala, 3 Fiala/lin, 4 as 2, stationary noise

sampling_step: 0.02           # s, measurements and filter (50 Hz)
plant_substeps: 8             # 2.5 ms plant step
filter_substeps: 4            # 5 ms filter-model step
integrator: semi_implicit     # euler | rk4 | semi_implicit (stiff wheel spins implicit); rk4 needs ~1 ms steps

# Paper Table 1 (large front-wheel-drive car)
vehicle:
  mass: 1150.0                # kg
  yaw_inertia: 1850.0         # kg m^2
  spin_inertia_f: 1.2         # kg m^2, lumped front wheels (the OCR reads "12, 1.2"; 1.2 each)
  spin_inertia_r: 1.2
  a: 1.064                    # m, CoG to front axle
  b: 1.596                    # m, CoG to rear axle
  drag_coefficient: 0.36
  frontal_area: 2.06          # m^2
  air_density: 1.29           # kg/m^3 (as printed: dry air near 0 degC)
  # as printed. The paper's own tables confirm it: its filters' rear wheel rolls freely at
  # vx / R, so the rear-spin estimate error is the vx estimate error / R^2, and its Tables
  # 6-7 give ratios of 24.6-27 (1 / 0.2^2 = 25; 0.3 m would give 11)
  wheel_radius: 0.2
  rolling_resistance: 0.012   # not in the paper: a typical car tyre on asphalt
  slip_speed_floor: 1.0       # m/s, slip denominators near standstill
  spin_speed_scale: 1.0       # rad/s, rolling resistance fades in below this spin

# Paper Table 2 (per lumped axle)
tyre:
  cx_f: 200.0e3               # N per unit longitudinal slip
  cx_r: 200.0e3
  cy_f: 140.0e3               # N/rad cornering stiffness
  cy_r: 120.0e3
  mu_static: 0.4              # Fiala friction at zero and full combined slip
  mu_dynamic: 0.2

manoeuvre:
  duration: 25.0              # s
  initial_speed: 10.0         # m/s
  target_speed: 25.0          # m/s, the paper's steady speed
  speed_gain: 200.0           # N m per m/s (1 kN of traction per m/s)
  torque_min: -200.0          # N m
  torque_max: 467.0           # N m: 2.3 kN of traction, 0.86 of the static front grip mu_s F_zf
                              # and 0.94 of the Fiala peak (2.49 kN): the front wheels do not spin
                              # (the paper gives no limit; see docs/vehicle_estimation.md)
  turn_start: 10.0            # s, right-hand turn once at speed
  turn_ramp: 1.0              # s
  turn_yaw_rate: 0.2          # rad/s reference; the P driver reaches about 0.15, a turn at the
                              # friction limit (3.8 m/s^2 against mu g = 3.9 at 25 m/s)
  yaw_gain: 0.5               # rad of steer per rad/s of yaw-rate error (1.0 destabilises the
                              # linear-tyre car with counter-phase rear steer at 10 m/s)
  steer_limit: 0.3            # rad
  disturbance:                # [start s, end s, factor on the front traction force]
    - [15.0, 17.5, 0.9]       # climbing
    - [17.5, 20.0, 1.1]       # descending
  # Traction control of the front drive (off: the driver's torque as it is). A PI law on
  # the front tread speed above the slip target takes torque away, so a torque above the
  # grip spins the wheels at a bounded slip (see TractionControl in manoeuvre.py).
  traction_control:
    enabled: false
    slip_limit: 0.15          # -, a usual traction-control target (10-20 %); the Fiala
                              # force peaks at 0.08 (2.49 kN) and is 1.7 % lower at 0.15
    gain: 150.0               # N m per m/s: half of I_f / (R dt) = 300, the torque that
                              # removes 1 m/s of spin excess in one 20 ms step
    integral_gain: 1500.0     # N m per m/s per s: a tenth of that per step (I_f / (R dt^2) = 15e3)

# The plant's noise. Measurement variances as the paper's measured errors (Table 6:
# 0.0376 for both velocities, 3.76e-5 yaw rate, 3.76 wheel spins); lateral acceleration
# (not given) a MEMS accelerometer's 0.03 m/s^2 std. Input disturbance: the drive torque
# of Table 5; the steer angle of a steady driver, 0.001 rad std (Table 5's 1e-4 rad^2,
# 0.57 deg of white steer noise, is kept as the filter's design value below).
noise:
  measurement_var: {vx: 0.0376, vy: 0.0376, yaw_rate: 3.76e-5, omega_f: 3.76, omega_r: 3.76, a_y: 1.0e-3}
  input_var: {torque: 10.0, steer_f: 1.0e-6, steer_r: 0.0}
  time_varying: {amplitude: 0.5, period: 5.0}   # variance x (1 + A sin(2 pi t / P)); subsets 1-3

# EKF design. The input disturbance of Table 5 enters through the model's input
# Jacobian; the state's own disturbance rate q is a small allowance (Table 5's state
# entries, 0.1-0.32, read as rates per second, let a filter follow its sensors and hide
# any model error). R = the sensors' variances (the paper tuned R by hand; its Table 5
# values 0.003162, 0.3162, 0.1, 3.162, 3.162 and 1e-4 for a_y ignore the yaw-rate sensor).
filter:
  tuning: project             # project: the entries below; paper: Table 5 (filter_tunings.paper)
  process_var: {vx: 1.0e-4, vy: 1.0e-4, yaw_rate: 1.0e-4, omega_f: 1.0e-4, omega_r: 1.0e-4}
  input_var: {torque: 10.0, steer_f: 1.0e-4, steer_r: 0.0}
  measurement_var: {vx: 0.0376, vy: 0.0376, yaw_rate: 3.76e-5, omega_f: 3.76, omega_r: 3.76, a_y: 1.0e-3}
  initial_var: {vx: 0.01, vy: 0.01, yaw_rate: 1.0e-4, omega_f: 1.0, omega_r: 1.0}

# The source paper's own EKF design, its Table 5 ("Disturbance and measurement covariances
# used for the KF design"), as printed: disturbances vx 0.1, vy 0.1, yaw rate 0.3162,
# front and rear spin 0.1, drive torque 10, steer 1e-4; measurements vx 0.003162,
# vy 0.3162, yaw rate 0.1, front and rear spin 3.162, lateral acceleration 1e-4. The
# paper gives no unit for the state disturbances; they are read as variance rates per
# second like process_var above (Q_k = q dt + G var_u G^T). It gives one steer entry
# (front; the rear steer is the RWS law's, from the estimate: 0) and no initial
# covariance (the filter's initial_var is kept). The plant's sensors are unchanged
# (noise.measurement_var), so this R trusts the vx sensor 12x more than its noise
# (0.003162 against 0.0376) and the yaw-rate sensor 2,700x less (0.1 against 3.76e-5).
filter_tunings:
  paper:
    process_var: {vx: 0.1, vy: 0.1, yaw_rate: 0.3162, omega_f: 0.1, omega_r: 0.1}
    input_var: {torque: 10.0, steer_f: 1.0e-4, steer_r: 0.0}
    measurement_var: {vx: 0.003162, vy: 0.3162, yaw_rate: 0.1, omega_f: 3.162, omega_r: 3.162, a_y: 1.0e-4}

# Adaptive filter on subset 3: the Fiala structure with an unknown friction coefficient
# (log-scale in the augmented state, multiplying mu_static and mu_dynamic), started from
# 2.5 x the plant's (mu = 1.0: the tyre hardly saturates, close to the linear filter).
# Parameters: mu, cy (both cornering stiffnesses), cy_f, cy_r. With cy and mu together
# the steady turn cannot separate stiffness from friction (both axles sit at the same
# fraction of their grip), so the default identifies the friction.
adaptive:
  enabled: true
  environments: [A, B, C, D]
  parameters: [mu]
  initial_scale: [2.5]              # x the plant's value
  initial_var: [0.5]                # of the log-scale
  process_var: [1.0e-7]             # random-walk rate of the log-scale, 1/s
  tolerance: 0.15                   # relative error allowed on the identified parameter

figure:
  environment: A                    # Fig. 2-like panels: this environment ...
  subsets: [2, 3]                   # ... matched and mismatched tyres
  seed: 0

results_dir: ${paths.root}/results/vehicle   # small tables to commit; null: run folder only

hydra:
  run:
    dir: ${paths.root}/outputs/vehicle/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
