# Look-ahead distance Delta of the LOS guidance (Eq. 5, not given by the paper) against the
# cross-track error, for the three controllers:
#   hil sweep bench_configs/campaign_lookahead.yaml --out runs/lookahead
# The paper's scenario otherwise (sil_paper.yaml); MSEs over 50-100 s, after convergence.
name: lookahead
duration_s: 100.0
metrics: {window_start_s: 50.0, window_end_s: 100.0}
campaign:
  controllers: [proposed, backstepping, sliding_mode]
  grid:
    controller.lookahead_m: [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
  seed: 1
