# (h) edges, joint6: mode j6 (J6 alone): 4 N m turns J6 towards +2700 deg (config/scenario.md "h_*"; board/robot.md "Edges").
# Run on config/cell.yaml without its walls and with the guidance modes of
# scripts/edges_experiment.py (free, then j1..j6: one joint free each). The push
# ramps in from 0.5 s and holds to 3.7 s: the arm meets the joint6 edge and rests there;
# from 3.7 s the operator pulls the other way for 2 s, then lets go.
duration: 6.5
initial_joints: [0, 0, -1.5708, 0, 1.5708, 46.6876]
noise: {force: 0.3, torque: 0.01}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.45, position: center}
  - {t: 6.3, position: released}
pendant:
  - {t: 0.02, button: mode}
  - {t: 0.09, button: mode}
  - {t: 0.16, button: mode}
  - {t: 0.23, button: mode}
  - {t: 0.30, button: mode}
  - {t: 0.37, button: mode}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, torque: [0, 0, 4]}
  - {t: 3.7, torque: [0, 0, 4]}
  - {t: 3.8, torque: [0, 0, -4]}
  - {t: 5.8, torque: [0, 0, -4]}
  - {t: 5.9}
