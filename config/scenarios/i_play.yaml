# Playback of the program config/scenarios/i_scan.yaml recorded (run with
# --program-in): the significant points of the walked half circle, linear
# moves with the blends and speeds the box chose; the operator holds the
# enabling device at center and presses play.
duration: 9.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # where i_scan.yaml starts
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 8.5, position: released}
pendant:
  - {t: 0.5, button: play}
