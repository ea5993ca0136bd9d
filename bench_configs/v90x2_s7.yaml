# A twin-thruster vehicle on the bench: two SINAMICS V90 drives behind ONE S7-1200, one DB pair
# per drive (port: DB10/DB11, starboard: DB12/DB13), and no rudder: the yaw moment comes from
# differential thrust (docs/allocation.md, "Twin thrusters").
#   hil run bench_configs/v90x2_s7.yaml
# The controller still demands a thrust and a yaw moment; the constrained allocation (yaw first,
# then surge, then least effort: bench.allocation_priority) splits them between the two
# propellers, N = 0.4 m x (T_port - T_starboard). As shipped the PLC is one emulated soft-PLC
# serving both drives (emu://v90?plc=stern: the devices that name the same plc share one
# emulator process); on the real bench both devices take the PLC's one address, e.g.
#   --set 'devices.port.url=s7://192.168.0.1?rack=0&slot=1'
#   --set 'devices.starboard.url=s7://192.168.0.1?rack=0&slot=1'
# Units are SI (m, s, rad, rad/s, N, N m); every key: docs/config.md (hil schema).
name: v90x2_s7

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

# Saturation of the generalised inputs (Section 5), as for the paper's bench.
limits: {tau_u_min: 0.0, tau_u_max: 500.0, tau_r_min: -400.0, tau_r_max: 400.0}

# The vehicle's actuators, each driven by the device of the same name (devices: below): the
# paper's propeller twice, 0.4 m either side of the centreline (yaw authority at full thrust
# ahead on one side and astern on the other: 0.4 x (1218 + 738) = 782 N m at any speed).
actuators:
  - name: port
    kind: propeller
    y_m: -0.4
    params: {diameter_m: 0.2, rho_kg_m3: 1025.0, k_t: 0.33, k_q: 0.042, k_t_reverse: 0.2,
             k_q_reverse: 0.03, thrust_deduction: 0.1}
  - name: starboard
    kind: propeller
    y_m: 0.4
    params: {diameter_m: 0.2, rho_kg_m3: 1025.0, k_t: 0.33, k_q: 0.042, k_t_reverse: 0.2,
             k_q_reverse: 0.03, thrust_deduction: 0.1}

controller:
  name: proposed              # proposed | backstepping | sliding_mode (hil run --controller)
  rate_hz: 100.0              # the control tick: state -> tau -> setpoints -> both devices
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
  plant_rate_hz: 500.0        # the plant process integrates the vehicle at this rate
  heartbeat_timeout_s: 0.5    # a bench process whose heartbeat stops this long is declared lost
  overrun_storm: 20           # this many late (overrun) control ticks within overrun_window_s
  overrun_window_s: 1.0       # stop the run (actuators to their safe state)
  safe_timeout_s: 3.0         # time for both drives' OFF1 ramp-downs
  realtime:
    controller_fifo_priority: 80   # SCHED_FIFO when permitted (a one-line notice if not)
    controller_cpu: -1             # pinned to the last CPU; the plant process sleeps
    lock_memory: true

devices:
  port:                       # drive 1: the bench's default DB pair (DB10 command, DB11 status)
    url: emu://v90?plc=stern  # real bench: s7://192.168.0.1?rack=0&slot=1
    limits:
      max_speed_rad_s: 314.16 # 3000 rpm, the V90's rated speed; enforced before the wire
      max_accel_rad_s2: 1500.0
    heartbeat: {timeout_s: 0.5}
    timeout_s: 0.05
    emulator:                 # this drive's model in the shared soft-PLC (ignored otherwise)
      scan_ms: 2              # the PLC's scan cycle (the same for every drive of the PLC)
      speed_time_constant_s: 0.05
      ramp_up_s: 0.3
      ramp_down_s: 0.3
      max_speed_rad_s: 314.16
      load_torque: true
  starboard:                  # drive 2 on the same PLC: its own DB pair, DB12 and DB13
    url: emu://v90?plc=stern  # real bench: the same s7:// address as port
    tags:
      command:
        pc_heartbeat: {db: 12, offset: 0, type: INT}
        control_word: {db: 12, offset: 2, type: WORD}
        speed_rad_s: {db: 12, offset: 4, type: REAL}
      status:
        plc_heartbeat: {db: 13, offset: 0, type: INT}
        status_word: {db: 13, offset: 2, type: WORD}
        speed_rad_s: {db: 13, offset: 4, type: REAL}
        torque_nm: {db: 13, offset: 8, type: REAL}
        fault_code: {db: 13, offset: 12, type: WORD}
        plc_status: {db: 13, offset: 14, type: WORD}
        setpoint_rad_s: {db: 13, offset: 16, type: REAL}
    limits:
      max_speed_rad_s: 314.16
      max_accel_rad_s2: 1500.0
    heartbeat: {timeout_s: 0.5}
    timeout_s: 0.05
    emulator:
      scan_ms: 2
      speed_time_constant_s: 0.05
      ramp_up_s: 0.3
      ramp_down_s: 0.3
      max_speed_rad_s: 314.16
      load_torque: true
