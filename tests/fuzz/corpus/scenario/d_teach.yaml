# Walk-through programming: teach three points (record_point), then release.
# Run with --program-out; config/scenarios/d_play.yaml plays the program back.
duration: 10.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 9.5, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.8, force: [8, 4, 0], torque: [0, 0, 0.6]}
  - {t: 2.0, force: [8, 4, 0], torque: [0, 0, 0.6]}
  - {t: 2.3}
  - {t: 3.6}
  - {t: 3.9, force: [-4, -10, 5]}
  - {t: 5.0, force: [-4, -10, 5]}
  - {t: 5.3}
  - {t: 6.6}
  - {t: 6.9, force: [-6, 5, -6], torque: [0.4, 0, -0.5]}
  - {t: 8.0, force: [-6, 5, -6], torque: [0.4, 0, -0.5]}
  - {t: 8.3}
pendant:
  - {t: 3.3, button: record_point}
  - {t: 6.3, button: record_point}
  - {t: 9.2, button: record_point}
