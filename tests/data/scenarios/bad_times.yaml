# Invalid on purpose (tests/integration/test_scenarios.cpp): operator key times
# must strictly increase; the third key goes back in time.
duration: 2.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]
operator:
  - {t: 0.0}
  - {t: 1.0, force: [5, 0, 0]}
  - {t: 0.5, force: [0, 0, 0]}
