sample_time_ms: 2
software_version: {major: 3, minor: 33, build: 7}
velocity_scale: 1.0
drive_on_delay_s: 0.5
axes_map: [0, 1, 2, 3, 4, 5]
calibration: [12.5, -40.25, 103.0, 7.75, -3.5, 21.0]
transmission: [147.0, -153.0, 141.0, 80.0, 91.0, 50.0]
coupling: {k54: 0.05, k64: 0.02, k65: 0.1}
following_error_rad: [0.05, 0.05, 0.05, 0.08, 0.08, 0.1]
current_limit_a: [20, 20, 15, 8, 8, 6]
servo: {bandwidth_hz: 15.0, damping: 1.0}
initial_q_deg: [0, 0, -90, 0, 90, 0]
max_speed_deg_s: [140, 160, 170, 450, 375, 550]
max_accel_rad_s2: [20, 20, 20, 35, 45, 45]
faults:
  drop_at: -1
  drop_count: 0
  delay_at: -1
  delay_ms: 0
  stop_at: -1
  drive_off_at_s: -1
