# REMUS 100 (Woods Hole Oceanographic Institution), reduced to the surge-sway-yaw model of
# Eq. (2): diagonal mass and added mass, linear + quadratic diagonal damping.
#
# Source: T. Prestero, "Verification of a Six-Degree of Freedom Simulation Model for the REMUS
# Autonomous Underwater Vehicle", MSc thesis, MIT / WHOI, 2001 (its tables of mass properties
# and hydrodynamic coefficients). The values below were checked against two public
# implementations that cite it: the REMUS.m of github.com/ArizaWilmerUTAS/Path-Following and
# the REMUS parameter file of GTRI's UUV6DOF plugin (mass 30.48 kg, inertia 3.45 kg m^2).
#   m = 30.48 kg, I_zz = 3.45 kg m^2,
#   X_udot = -0.93 kg, Y_vdot = -35.5 kg, N_rdot = -4.88 kg m^2 (added mass),
#   X_u|u| = -1.62 kg/m, Y_v|v| = -1310 kg/m, N_r|r| = -94.0 kg m^2 (axial and cross-flow drag),
#   Y_uv = -28.6 kg/m (body and fin lift), N_ur = -2.00 kg m (added mass cross term and fin lift).
#
# Reduction (ours, not Prestero's): Prestero's model has no linear damping; its lift terms
# Y_uv u v and N_ur u r are linear in v and r at a given surge speed, so they become the linear
# damping at the scenario's desired surge u0 = 1.0 m/s: Y_v = -Y_uv u0 = 28.6 kg/s,
# N_r = -N_ur u0 = 2.0 kg m^2/s; X_u = 0. Dropped: the off-diagonal added masses
# (Y_rdot = N_vdot = 1.93), the Munk moment N_uv u v (-24.0 kg), Y_ur, Y_r|r|, N_v|v|, roll,
# pitch and heave. So this is a REMUS-sized vehicle with REMUS's inertia and drag, not a
# faithful REMUS: a law tuned on the paper's 185 kg vehicle can be tried on one 6x lighter
# with 10x less yaw inertia. The input limits stay the scenario's (limits:), sized for the
# paper's vehicle: lower them for this one.
name: remus100
source: >-
  T. Prestero, Verification of a Six-Degree of Freedom Simulation Model for the REMUS
  Autonomous Underwater Vehicle, MSc thesis, MIT/WHOI, 2001; reduced to 3 DOF at u0 = 1 m/s.
params:
  m: 30.48        # kg
  I_z: 3.45       # kg m^2
  X_udot: -0.93   # kg
  Y_vdot: -35.5   # kg
  N_rdot: -4.88   # kg m^2
  X_u: 0.0        # kg/s   (none in Prestero's model)
  X_uu: 1.62      # kg/m
  Y_v: 28.6       # kg/s   (-Y_uv u0)
  Y_vv: 1310.0    # kg/m
  N_r: 2.0        # kg m^2/s (-N_ur u0)
  N_rr: 94.0      # kg m^2
