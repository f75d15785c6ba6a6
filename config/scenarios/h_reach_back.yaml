# (h) edges, reach_back: a 30 N push along the arm, base turned to 120 deg (backwards, -x -y) (config/scenario.md "h_*"; board/robot.md "Edges").
# Run on config/cell.yaml without its walls and with the guidance modes of
# scripts/edges_experiment.py (free, then j1..j6: one joint free each). The push
# ramps in from 0.5 s and holds to 3.7 s: the arm meets the reach edge and rests there;
# from 3.7 s the operator pulls the other way for 2 s, then lets go.
duration: 6.5
initial_joints: [2.0944, -0.1745, -1.4835, 0, 1.6581, 0]
noise: {force: 0.3, torque: 0.01}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.45, position: center}
  - {t: 6.3, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, force: [-7.32, -12.68, 26.18]}
  - {t: 3.7, force: [-7.32, -12.68, 26.18]}
  - {t: 3.8, force: [7.32, 12.68, -26.18]}
  - {t: 5.8, force: [7.32, 12.68, -26.18]}
  - {t: 5.9}
