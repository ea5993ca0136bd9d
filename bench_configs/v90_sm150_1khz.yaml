# The paper's semi-physical experiment (Section 6) at a 1 kHz control tick, the rate of the
# paper's own simulation (Section 5): v90_sm150.yaml with the tick, the plant's step and the
# servo's RS-485 line made fast enough for it.
#   hil run bench_configs/v90_sm150_1khz.yaml
#   hil check bench_configs/v90_sm150_1khz.yaml    # the servo line's wire time per tick
# At 1 kHz a tick has 1 ms for the state, the law, the allocation and both devices: the S7
# round trip (~0.3 ms on loopback) and the servo's frames (~0.4 ms at 1 Mbaud: at 115200 baud
# one exchange alone takes ~3 ms) run at the same time, the servo's in a worker thread
# (docs/bench.md, "One tick"). A real SM150 takes 1 Mbaud (its ID and baud set with Feetech's
# FD tool); a real S7-1200's cycle and its Ethernet turnaround bound what the PLC side can give.
# For the real bench swap the URLs as in v90_sm150.yaml, with the servo's line at 1 Mbaud:
#   --set 'devices.propeller.url=s7://192.168.0.1?rack=0&slot=1'
#   --set 'devices.rudder.url=/dev/ttyUSB0?baud=1000000&id=1'
# Units are SI (m, s, rad, rad/s, N, N m). Every key, its unit, bounds and default: docs/config.md
# (hil schema); hil check --resolved prints every value a run uses, drivers' defaults included.
name: v90_sm150_1khz

duration_s: 120.0             # real seconds on the bench (hil run --duration S to change)
metrics:                      # MSE window: after the initial convergence (~20 s from the 11 m
  window_start_s: 20.0        # offset), across the t = 50 s switch of Eq. (18); clipped to
  window_end_s: 120.0         # the run (a --duration 30 run has 10 s of it)

plant:
  # Section 5's initial state: x = 8 m, y = -8 m, psi = pi/2, u = 0.1 m/s.
  initial: {x: 8.0, y: -8.0, psi: 1.5707963267948966, u: 0.1, v: 0.0, r: 0.0, w0: 0.0}
  disturbance: {type: eq18, switch_time_s: 50.0, scale: 1.0}

# The curved path of the simulation: y = A sin(x / B).
path:
  type: sinusoid
  sinusoid: {amplitude_m: 10.0, length_m: 20.0, x0: 0.0, y0: 0.0}

# Saturation of the generalised inputs (Section 5). What the actuators can really give is
# smaller where they saturate: the allocation clips the propeller speed and rudder angle.
# The actuator physics (controller/allocation.py): the plant turns the *reported* shaft speed
# into thrust T = rho D^4 K_T n|n| (1 - t_d) (plant/propeller.py: D = 0.2 m, 500 N at 1922 rpm)
# and the *reported* rudder angle into yaw moment N = K_N u|u| delta (plant/rudder.py, with the
# rudder area sized so that 35 deg at u = 1 m/s gives the paper's 400 N m: K_N = 656); the
# allocation inverts both at the present surge speed.
limits: {tau_u_min: 0.0, tau_u_max: 500.0, tau_r_min: -400.0, tau_r_max: 400.0}

# The actuator physics above, every value spelled out (controller/allocation.py ActuatorSpec;
# a key left out takes plant/propeller.py's or plant/rudder.py's default, whose rudder is a
# small 0.03 m2 blade with 17.7 N m at 1 m/s: too weak for this path).
actuators:
  propeller: {diameter_m: 0.2, rho_kg_m3: 1025.0, k_t: 0.33, k_q: 0.042, k_t_reverse: 0.2,
              k_q_reverse: 0.03, thrust_deduction: 0.1}
  # the rudder's travel is devices.rudder.limits.angle_rad (below), not repeated here
  rudder: {area_m2: 0.677, rho_kg_m3: 1025.0, lift_slope_per_rad: 2.1, lever_arm_m: 0.9,
           stall_angle_rad: 0.61, hinge_arm_m: 0.02, min_speed_m_s: 0.3}

controller:
  name: proposed              # proposed | backstepping | sliding_mode (hil run --controller)
  rate_hz: 1000.0             # the control tick: state -> tau -> setpoints -> both devices
  u_d: 1.0                    # desired surge velocity [m/s]
  lookahead_m: 3.0            # LOS look-ahead Delta (Eq. 5)
  # The paper's structure with gains retuned for real actuators: at 100 Hz the loop sees 20-40
  # ms of exchange, ramp and slew delay, against which Section 5's k_u = 20, k_r = 40 (tuned
  # for ideal inputs at 1 kHz) limit-cycle. These keep the errata's conditions (k_psi > 1,
  # k_u > 3/2, k_r > 4, k_chi_u > k_u/2 + 1/2, k_chi_r > k_r/2 + 1/2) and stay stable up to
  # ~80 ms of actuator delay in an offline check; ESOs and command filters as in Section 5.
  proposed:
    k_x: 10.0
    k_psi: 2.0
    k_u: 5.0
    k_r: 20.0
    k_chi_u: 10.0
    k_chi_r: 25.0

bench:
  plant_rate_hz: 1000.0       # the plant process integrates the vehicle at this rate
  heartbeat_timeout_s: 0.5    # a bench process whose heartbeat stops this long is declared lost
  overrun_storm: 20           # this many late (overrun) control ticks within overrun_window_s
  overrun_window_s: 1.0       # stop the run (actuators to their safe state)
  safe_timeout_s: 3.0         # time for the OFF1 ramp-down and the rudder's return to centre
  realtime:
    controller_fifo_priority: 80   # SCHED_FIFO when permitted (a one-line notice if not)
    controller_cpu: -1             # pinned to the last CPU; the plant process sleeps
    lock_memory: true

devices:
  propeller:
    url: emu://v90            # real bench: s7://192.168.0.1?rack=0&slot=1
    limits:
      max_speed_rad_s: 314.16 # 3000 rpm, the V90's rated speed; enforced before the wire
      max_accel_rad_s2: 1500.0 # the setpoint's slope; the drive's own ramp is below
    heartbeat: {timeout_s: 0.5}   # the S7 link's timeout, both ways: the PC drops the link when
                                  # the PLC's counter stops this long, the PLC (and its emulator)
                                  # stops the drive when the PC's does
    timeout_s: 0.05           # bound of one exchange [s]
    emulator:                 # the soft-PLC + V90 model behind emu://v90 (ignored otherwise)
      scan_ms: 2              # PLC scan cycle
      speed_time_constant_s: 0.05 # the drive's speed loop, first order
      ramp_up_s: 0.3          # ramp-function generator 0 -> max speed (p1120)
      ramp_down_s: 0.3        # and back (p1121): the OFF1 ramp of the safe state
      max_speed_rad_s: 314.16
      load_torque: true       # the propeller's torque Q(n) loads the emulated shaft
  rudder:
    url: emu://sm150          # real bench: /dev/ttyUSB0?baud=1000000&id=1
    limits:
      angle_rad: 0.61         # +-35 deg of rudder travel
      rate_rad_s: 4.0         # slew-rate limit of the setpoint (the SM150's own speed)
    retries: 1                # one retry of a missing or bad reply within the tick
    emulator:                 # the pty servo model behind emu://sm150 (ignored otherwise)
      id: 1
      baud: 1000000           # wire time of a real RS-485 bus at this rate is emulated
      slew_rate_rad_s: 4.0    # top speed of the output shaft
      acceleration_rad_s2: 60.0
