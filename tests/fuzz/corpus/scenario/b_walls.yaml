# Paper section 4, Figs. 12-13: a square path that touches the three virtual
# walls (front at x = 1.1 m, left and right at y = +-0.4 m). The operator
# pushes towards the front wall, leans on it (25 N, steady penetration F/K =
# 5 mm; it holds the tool's orientation against the wall's moment about P)
# while sliding left, then along the left wall back, across to the
# right wall and along it, and back to the start.
duration: 22.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 21.5, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 1.0, force: [12, 0, 0]}
  - {t: 3.0, force: [12, 0, 0]}
  - {t: 3.5, force: [25, 0, 0], torque: [0, -3.75, 0]}
  - {t: 4.5, force: [25, 0, 0], torque: [0, -3.75, 0]}
  - {t: 5.0, force: [25, 10, 0], torque: [0, -3.75, 0]}
  - {t: 7.5, force: [25, 10, 0], torque: [0, -3.75, 0]}
  - {t: 8.0, force: [0, 25, 0], torque: [3.75, 0, 0]}
  - {t: 9.0, force: [0, 25, 0], torque: [3.75, 0, 0]}
  - {t: 9.5, force: [-10, 25, 0], torque: [3.75, 0, 0]}
  - {t: 12.0, force: [-10, 25, 0], torque: [3.75, 0, 0]}
  - {t: 12.5, force: [0, -10, 0]}
  - {t: 17.0, force: [0, -10, 0]}
  - {t: 17.5, force: [0, -25, 0], torque: [-3.75, 0, 0]}
  - {t: 18.5, force: [0, -25, 0], torque: [-3.75, 0, 0]}
  - {t: 19.0, force: [10, 20, 0]}
  - {t: 20.5, force: [10, 20, 0]}
  - {t: 21.0}
