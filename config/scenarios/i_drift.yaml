# (i) hands-off drift (config/sensor.md, "Drift"): the robot stands with the
# enabling device released for 10 minutes while the sensor's zero drifts 4 N
# (and 0.07 N m) in the first 5 minutes, about what users of force-guided
# robots measure, and keeps that offset; the box tracks it. Then the operator
# takes the robot (center) without touching the handle for 3 s (config/cell.yaml
# has no deadband: any residual force would move it), guides it about 8 cm
# along x and back, and lets go. scripts/plot_drift.py draws the learned
# correction against the injected drift and the creep after taking.
duration: 612.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 600.0, position: center}
  - {t: 610.0, position: released}
operator:
  - {t: 0.0}
  - {t: 603.0}
  - {t: 603.3, force: [3, 0, 0]}
  - {t: 604.5, force: [3, 0, 0]}
  - {t: 604.8}
  - {t: 606.0}
  - {t: 606.3, force: [-3, 0, 0]}
  - {t: 607.5, force: [-3, 0, 0]}
  - {t: 607.8}
faults:
  - {t: 1.0, kind: sensor_drift, duration: 300.0, rate: [0.01, -0.008, 0.004, 0.0002, 0.0001, 0]}
