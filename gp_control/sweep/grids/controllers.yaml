# Robustness of the tracking controllers of `gpc run controllers`, one fault axis at a time around the nominal
# point (the default mismatch), every law in its safety stack, on the iiwa tracking the joint sinusoid of
# `gpc sim` for 10 s. 7 laws x 3 seeds x 20 fault settings (nominal + 19) = 420 cells (about 1.4 s of CPU each):
#   gpc sweep sim --grid controllers --out results/sweep/controllers            # 2 local workers
#   gpc sweep sim --grid controllers --backend ray --address HOST:6379 --out ...  # a Ray cluster
# For a full product instead of one-at-a-time, move the fault axes from `cells` into `product`.
experiment: sim
description: tracking controllers on the iiwa under one fault at a time around the default mismatch (3 seeds)
base:                        # the nominal point
  robot: iiwa7
  seconds: 10.0
  safety: true
  model_error: 0.2           # +-20 % inertial parameters (the default mismatch)
  counts_per_rev: 262144     # 2^18, the iiwa's encoder
  encoder_noise: 0.0         # rad
  torque_noise: 0.0          # N m
  delay: 0                   # control periods of 1 ms
  payload: 0.0               # kg
  payload_time: 2.0          # s: a payload is picked up during the motion
product:
  controller: [feedforward_pd, feedforward_variable_pd, computed_torque, fl_pid, passivity, pd_gravity,
               sliding_mode]
  seed: [0, 1, 2]            # model perturbation, encoder and torque noise draws
cells:
  - {}                                       # nominal
  - {model_error: [0.0, 0.4, 0.6, 0.8]}      # parameter error (0 = exact model)
  - {counts_per_rev: [256, 1024, 4096]}      # encoder resolution
  - {encoder_noise: [0.001, 0.003, 0.01]}    # encoder noise [rad]
  - {torque_noise: [5.0, 20.0, 50.0]}        # torque noise [N m]
  - {delay: [10, 30, 60]}                    # control delay [steps = ms]
  - {payload: [2.0, 5.0, 10.0]}              # unmodelled payload [kg] from t = 2 s
method: controller
faults:
  parameter_error: [model_error]
  encoder: [counts_per_rev, encoder_noise]
  torque_noise: [torque_noise]
  delay: [delay]
  payload: [payload]
success: {metric: rms_error_norm, max: 0.25}   # rad, RMS over the run of ||q_d - q||
metrics: [rms_error_norm, max_error_overall]
