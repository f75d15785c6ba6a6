# Paper section 4, Figs. 14-15: fast pushes along x, y and z against the
# 250 mm/s limit (D_safe 800 N s/m, dv_safe 0.01 m/s). With the constant
# 50 N s/m alone a 40 N push would reach 0.8 m/s; the safety friction and,
# behind it, the speed governor keep P, flange and TCP at or below 0.25 m/s.
duration: 16.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 15.5, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, force: [40, 0, 0]}
  - {t: 1.5, force: [40, 0, 0]}
  - {t: 1.7, force: [-40, 0, 0]}
  - {t: 3.1, force: [-40, 0, 0]}
  - {t: 3.3, force: [40, 0, 0]}
  - {t: 3.9, force: [40, 0, 0]}
  - {t: 4.1}
  - {t: 5.0}
  - {t: 5.2, force: [0, 60, 0]}
  - {t: 6.0, force: [0, 60, 0]}
  - {t: 6.2, force: [0, -60, 0]}
  - {t: 7.6, force: [0, -60, 0]}
  - {t: 7.8, force: [0, 60, 0]}
  - {t: 8.4, force: [0, 60, 0]}
  - {t: 8.6}
  - {t: 9.5}
  - {t: 9.7, force: [0, 0, 80]}
  - {t: 10.1, force: [0, 0, 80]}
  - {t: 10.3, force: [0, 0, -80]}
  - {t: 11.1, force: [0, 0, -80]}
  - {t: 11.3, force: [0, 0, 80]}
  - {t: 11.7, force: [0, 0, 80]}
  - {t: 12.9}
