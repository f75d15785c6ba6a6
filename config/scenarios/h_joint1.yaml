# (h) edges, joint1: mode j1 (J1 alone): 20 N sideways turns J1 towards +170 deg (config/scenario.md "h_*"; board/robot.md "Edges").
# Run on config/cell.yaml without its walls and with the guidance modes of
# scripts/edges_experiment.py (free, then j1..j6: one joint free each). The push
# ramps in from 0.5 s and holds to 3.7 s: the arm meets the joint1 edge and rests there;
# from 3.7 s the operator pulls the other way for 2 s, then lets go.
duration: 6.5
initial_joints: [2.5307, 0, -1.5708, 0, 1.5708, 0]
noise: {force: 0.3, torque: 0.01}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.45, position: center}
  - {t: 6.3, position: released}
pendant:
  - {t: 0.02, button: mode}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, force: [-11.47, 16.38, 0]}
  - {t: 3.7, force: [-11.47, 16.38, 0]}
  - {t: 3.8, force: [11.47, -16.38, 0]}
  - {t: 5.8, force: [11.47, -16.38, 0]}
  - {t: 5.9}
