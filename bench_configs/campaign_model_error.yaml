# +-20 % model error, Monte Carlo, for the three controllers: each draw scales every parameter
# of the controllers' copy of the vehicle model by its own factor, uniform in [0.8, 1.2]; the
# three controllers see the same draws (common random numbers).
#   hil sweep bench_configs/campaign_model_error.yaml --out runs/model_error
name: model_error
duration_s: 100.0
metrics: {window_start_s: 50.0, window_end_s: 100.0}
campaign:
  controllers: [proposed, backstepping, sliding_mode]
  monte_carlo: 20
  vary:
    controller.model_error.m: uniform(0.8, 1.2)
    controller.model_error.I_z: uniform(0.8, 1.2)
    controller.model_error.X_udot: uniform(0.8, 1.2)
    controller.model_error.Y_vdot: uniform(0.8, 1.2)
    controller.model_error.N_rdot: uniform(0.8, 1.2)
    controller.model_error.X_u: uniform(0.8, 1.2)
    controller.model_error.X_uu: uniform(0.8, 1.2)
    controller.model_error.Y_v: uniform(0.8, 1.2)
    controller.model_error.Y_vv: uniform(0.8, 1.2)
    controller.model_error.N_r: uniform(0.8, 1.2)
    controller.model_error.N_rr: uniform(0.8, 1.2)
  seed: 1
