# Sensor noise, which the paper blames for the fluctuation of u and r on its bench (Fig. 14):
# Gaussian noise on the measured surge velocity u and yaw rate r (standard deviations in m/s and
# rad/s; plant/sensors.py) for the three controllers, the same noise sequence for each (the
# campaign's seed):
#   hil sweep bench_configs/campaign_noise.yaml --out runs/noise
name: noise
duration_s: 100.0
metrics: {window_start_s: 50.0, window_end_s: 100.0}
campaign:
  controllers: [proposed, backstepping, sliding_mode]
  grid:
    plant.sensors.noise_u_m_s: [0.0, 0.01, 0.03]
    plant.sensors.noise_r_rad_s: [0.0, 0.003, 0.01]
  seed: 1
