# Paper section 4, Figs. 8-10: free motion of the 50 kg, 5 cm sphere with
# translations and rotations. The operator grabs the handle at 0.3 s and
# pushes along x, y and z, then twists about z and x, then both at once.
# Forces stay below D * 0.25 m/s so the speed limit stays out of the way and
# the filters can be compared with the exact nonlinear model.
duration: 24.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down: TCP 0.45 m high
noise: {force: 0.05, torque: 0.002}
drive_on_at: 0.0
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 23.5, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 1.0, force: [8, 0, 0]}
  - {t: 2.0, force: [8, 0, 0]}
  - {t: 2.6, force: [-8, 0, 0]}
  - {t: 3.6, force: [-8, 0, 0]}
  - {t: 4.0}
  - {t: 4.4, force: [0, 8, 0]}
  - {t: 5.4, force: [0, 8, 0]}
  - {t: 6.0, force: [0, -8, 0]}
  - {t: 7.0, force: [0, -8, 0]}
  - {t: 7.4}
  - {t: 7.8, force: [0, 0, 7]}
  - {t: 8.8, force: [0, 0, 7]}
  - {t: 9.4, force: [0, 0, -7]}
  - {t: 10.4, force: [0, 0, -7]}
  - {t: 10.8}
  - {t: 11.2, torque: [0, 0, 1.5]}
  - {t: 13.2, torque: [0, 0, 1.5]}
  - {t: 13.8, torque: [0, 0, -1.5]}
  - {t: 15.8, torque: [0, 0, -1.5]}
  - {t: 16.2}
  - {t: 16.6, torque: [0.8, 0, 0]}
  - {t: 17.6, torque: [0.8, 0, 0]}
  - {t: 18.2, torque: [-0.8, 0, 0]}
  - {t: 19.2, torque: [-0.8, 0, 0]}
  - {t: 19.6}
  - {t: 20.0, force: [6, -5, 3], torque: [0.4, 0.3, 1.0]}
  - {t: 21.0, force: [6, -5, 3], torque: [0.4, 0.3, 1.0]}
  - {t: 21.8, force: [-6, 5, -3], torque: [-0.4, -0.3, -1.0]}
  - {t: 22.8, force: [-6, 5, -3], torque: [-0.4, -0.3, -1.0]}
  - {t: 23.2}
