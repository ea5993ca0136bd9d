# Does the auxiliary saturation compensator help when saturation is sustained?
#   hil sweep bench_configs/campaign_saturation.yaml --out runs/saturation
# The paper's scenario (every key not given here is the paper's Section 5, see sil_paper.yaml)
# with the disturbance of Eq. (18) scaled up and faster desired surge speeds: at u_d = 2 m/s the
# surge drag alone (X_u u + X_uu u^2 = 540 N) exceeds tau_u_max = 500 N, so tau_u saturates for
# the whole run. The baselines are clipped to the same limits (saturate_baselines).
# campaign_compensator.yaml runs the proposed law with its compensators on and off.
name: saturation
duration_s: 100.0
metrics: {window_start_s: 50.0, window_end_s: 100.0}
controller:
  saturate_baselines: true
campaign:
  controllers: [proposed, backstepping, sliding_mode]
  grid:
    plant.disturbance.scale: [1.0, 2.0, 3.0]
    controller.u_d: [1.0, 1.5, 2.0]
  seed: 1
