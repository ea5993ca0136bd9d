# The proposed law with its auxiliary saturation compensators on (gamma = 0.2, the paper's) and
# off (gamma = 0: chi stays 0) in each channel, under sustained saturation:
#   hil sweep bench_configs/campaign_compensator.yaml --out runs/compensator
# The scenario of campaign_saturation.yaml: Eq. (18) scaled, u_d up to 2 m/s (tau_u saturated).
name: compensator
duration_s: 100.0
metrics: {window_start_s: 50.0, window_end_s: 100.0}
campaign:
  controllers: [proposed]
  grid:
    controller.proposed.gamma_u: [0.0, 0.2]
    controller.proposed.gamma_r: [0.0, 0.2]
    plant.disturbance.scale: [1.0, 3.0]
    controller.u_d: [1.0, 2.0]
  seed: 1
