# The 3-DOF AUV of the paper's Section 5 (Eq. 1-2): the set the paper takes from its refs.
# [7, 20, 50] without printing it, as widely used for this model in public code (the paper's
# errata, "Hydrodynamic parameters"). The model's defaults (plant/params.py, VehicleParams;
# tests/test_vehicles.py checks they agree); damping as positive magnitudes.
name: paper
source: >-
  Robust Path-Following Control for AUV under Multiple Uncertainties and Input Saturation
  (MDPI 2023), Section 5, via its refs. [7, 20, 50]; the set as in the errata's reference
  implementation.
params:
  m: 185.0        # kg
  I_z: 50.0       # kg m^2
  X_udot: -30.0   # kg
  Y_vdot: -80.0   # kg
  N_rdot: -30.0   # kg m^2
  X_u: 70.0       # kg/s
  X_uu: 100.0     # kg/m
  Y_v: 100.0      # kg/s
  Y_vv: 200.0     # kg/m
  N_r: 50.0       # kg m^2/s
  N_rr: 100.0     # kg m^2
