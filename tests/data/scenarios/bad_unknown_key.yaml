# Invalid on purpose (tests/integration/test_scenarios.cpp): an unknown key.
duration: 1.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]
operater:
  - {t: 0.0}
