# A 3 N drift of Fx over 60 s hands-off, then the operator takes the robot.
duration: 64.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 61.0, position: center}
operator:
  - {t: 0.0}
faults:
  - {t: 1.0, kind: sensor_drift, duration: 60.0, rate: [0.05, 0, 0, 0, 0, 0]}
