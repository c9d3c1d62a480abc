# Online-learning FBL on the iiwa over seeds and faults (one cell = one `gpc run online-fbl` without its
# robustness studies: nominal, learned and oracle runs of 16 s):
#   gpc sweep online-fbl --grid online_fbl --workers 2 --out results/sweep/online_fbl
experiment: online-fbl
description: online-learning FBL, 5 seeds x (nominal, model error, encoder resolution and noise, payload-free) - learned vs nominal
base:
  robustness: false
  seconds: 16.0
product:
  seed: [0, 1, 2, 3, 4]
cells:
  - {}                                    # the nominal point (±20 % model error, 2^18 encoders)
  - {model_error: [0.1, 0.3, 0.4]}        # relative parameter error
  - {counts_per_rev: [16384, 1048576]}    # encoder resolution
  - {jerk_density: [10.0, 1000.0]}        # the estimator's tuning
method: rule
faults:
  parameter_error: [model_error]
  encoder_resolution: [counts_per_rev]
  estimator_tuning: [jerk_density]
success: {metric: improvement_last_period, min: 10.0}   # nominal / learned last-period RMS, the issue's goal
metrics: [improvement_last_period, learned.last_period_rms_error_norm, nominal.last_period_rms_error_norm]
