# (h) edges, reach_up: a 30 N push along the arm pointing up, base turned to 150 deg (config/scenario.md "h_*"; board/robot.md "Edges").
# Run on config/cell.yaml without its walls and with the guidance modes of
# scripts/edges_experiment.py (free, then j1..j6: one joint free each). The push
# ramps in from 0.5 s and holds to 3.7 s: the arm meets the reach edge and rests there;
# from 3.7 s the operator pulls the other way for 2 s, then lets go.
duration: 6.5
initial_joints: [2.618, -0.3491, -1.3963, 0, 1.7453, 0]
noise: {force: 0.3, torque: 0.01}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.45, position: center}
  - {t: 6.3, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, force: [-7.38, -4.26, 28.76]}
  - {t: 3.7, force: [-7.38, -4.26, 28.76]}
  - {t: 3.8, force: [7.38, 4.26, -28.76]}
  - {t: 5.8, force: [7.38, 4.26, -28.76]}
  - {t: 5.9}
