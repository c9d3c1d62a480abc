# A tiny grid of fast `gpc sim` cells (0.3 s of simulated time each) for the tests and a first try:
#   gpc sweep sim --grid tiny --out /tmp/tiny-sweep
experiment: sim
description: tiny test grid - 2 controllers x 2 seeds x (nominal, torque noise, delay) on the WAM, 0.3 s each
base:
  robot: wam4
  seconds: 0.3
  safety: true
product:
  controller: [computed_torque, pd_gravity]
  seed: [0, 1]
cells:
  - {}                      # the nominal point
  - {torque_noise: 0.5}     # N m
  - {delay: [3, 6]}         # control periods
method: controller
faults:
  torque_noise: [torque_noise]
  delay: [delay]
success: {metric: rms_error_norm, max: 0.21}   # rad
metrics: [rms_error_norm, max_error_overall]
