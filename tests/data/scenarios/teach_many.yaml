# Teaching session with many program-file writes, for the power-loss test
# (tests/integration/test_powerloss.cpp kills `wtp sim --program-out` at random
# moments): continuous recording (record_toggle) from 0.5 s to 11.8 s and a
# record_point every 0.25 s, while the operator moves the tool around gently.
duration: 12.5
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 12.2, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 1.0, force: [6.00, 0.00, 0.00]}
  - {t: 1.5, force: [4.24, 4.24, 3.00]}
  - {t: 2.0, force: [0.00, 6.00, 0.00]}
  - {t: 2.5, force: [-4.24, 4.24, -3.00]}
  - {t: 3.0, force: [-6.00, 0.00, -0.00]}
  - {t: 3.5, force: [-4.24, -4.24, 3.00]}
  - {t: 4.0, force: [-0.00, -6.00, 0.00]}
  - {t: 4.5, force: [4.24, -4.24, -3.00]}
  - {t: 5.0, force: [6.00, -0.00, -0.00]}
  - {t: 5.5, force: [4.24, 4.24, 3.00]}
  - {t: 6.0, force: [0.00, 6.00, 0.00]}
  - {t: 6.5, force: [-4.24, 4.24, -3.00]}
  - {t: 7.0, force: [-6.00, 0.00, -0.00]}
  - {t: 7.5, force: [-4.24, -4.24, 3.00]}
  - {t: 8.0, force: [-0.00, -6.00, 0.00]}
  - {t: 8.5, force: [4.24, -4.24, -3.00]}
  - {t: 9.0, force: [6.00, -0.00, -0.00]}
  - {t: 9.5, force: [4.24, 4.24, 3.00]}
  - {t: 10.0, force: [0.00, 6.00, 0.00]}
  - {t: 10.5, force: [-4.24, 4.24, -3.00]}
  - {t: 11.0, force: [-6.00, 0.00, -0.00]}
  - {t: 11.5}
pendant:
  - {t: 0.5, button: record_toggle}
  - {t: 0.60, button: record_point}
  - {t: 0.85, button: record_point}
  - {t: 1.10, button: record_point}
  - {t: 1.35, button: record_point}
  - {t: 1.60, button: record_point}
  - {t: 1.85, button: record_point}
  - {t: 2.10, button: record_point}
  - {t: 2.35, button: record_point}
  - {t: 2.60, button: record_point}
  - {t: 2.85, button: record_point}
  - {t: 3.10, button: record_point}
  - {t: 3.35, button: record_point}
  - {t: 3.60, button: record_point}
  - {t: 3.85, button: record_point}
  - {t: 4.10, button: record_point}
  - {t: 4.35, button: record_point}
  - {t: 4.60, button: record_point}
  - {t: 4.85, button: record_point}
  - {t: 5.10, button: record_point}
  - {t: 5.35, button: record_point}
  - {t: 5.60, button: record_point}
  - {t: 5.85, button: record_point}
  - {t: 6.10, button: record_point}
  - {t: 6.35, button: record_point}
  - {t: 6.60, button: record_point}
  - {t: 6.85, button: record_point}
  - {t: 7.10, button: record_point}
  - {t: 7.35, button: record_point}
  - {t: 7.60, button: record_point}
  - {t: 7.85, button: record_point}
  - {t: 8.10, button: record_point}
  - {t: 8.35, button: record_point}
  - {t: 8.60, button: record_point}
  - {t: 8.85, button: record_point}
  - {t: 9.10, button: record_point}
  - {t: 9.35, button: record_point}
  - {t: 9.60, button: record_point}
  - {t: 9.85, button: record_point}
  - {t: 10.10, button: record_point}
  - {t: 10.35, button: record_point}
  - {t: 10.60, button: record_point}
  - {t: 10.85, button: record_point}
  - {t: 11.10, button: record_point}
  - {t: 11.35, button: record_point}
  - {t: 11.60, button: record_point}
  - {t: 11.8, button: record_toggle}
