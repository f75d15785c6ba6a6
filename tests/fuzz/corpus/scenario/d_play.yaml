# Playback of the program taught by d_teach.yaml (run with --program-in):
# the operator holds the enabling device at center and presses play; the
# robot moves through the three points in order and stops on the last one.
duration: 16.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 15.5, position: released}
pendant:
  - {t: 0.5, button: play}
