format: hil-profile/1
model: sm150
kind: servo
device: rudder
source: runs/20261224-173544-excite-rudder
emulator:
  dead_time_s: 0.017497
  slew_rate_rad_s: 2.789305
  acceleration_rad_s2: 44.54675
  position_gain_1_s: 20.668556
  deadband_counts: 8
  backlash_rad: 0.000102
parameters:
  dead_time_s:
    value: 0.017497
    std: 1.0e-05
    unit: s
    fitted: true
    meaning: delay before a new goal acts
  max_speed_rad_s:
    value: 2.789305
    std: 0.003872
    unit: rad/s
    fitted: true
    meaning: top speed
  acceleration_rad_s2:
    value: 44.54675
    std: 0.121428
    unit: rad/s^2
    fitted: true
    meaning: acceleration limit
  position_gain_1_s:
    value: 20.668556
    std: 0.011968
    unit: 1/s
    fitted: true
    meaning: position loop gain
  dead_band_rad:
    value: 0.012272
    std: 0.0
    unit: rad
    fitted: false
    meaning: error a shaft at rest does not correct
  backlash_rad:
    value: 0.000102
    std: 7.7e-05
    unit: rad
    fitted: true
    meaning: play between motor and shaft
fit:
  estimation_percent: 99.24
  validation_percent: 99.18
