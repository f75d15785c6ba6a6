# Tool identification (README "Tool identification"). The sensor really
# carries 2.7 kg at (30, -20, 80) mm in S; config/cell.yaml says 1.0 kg at
# (0, 0, 50) mm, and the boot bias is taken with that wrong tool.
#  0.3 s   the operator grips the handle (guiding) and turns the tool 60 deg
#          about world (1, -1, 0) (J5 stays clear of the wrist edge at 20 deg,
#          board/robot.md "Edges"), then lets go at 2.5 s: the wrong compensation
#          shows as a push of about 16 N and the robot creeps (before);
#  3.0 s   identify (while guiding: stopping first): the wrist alone moves
#          through 7 orientations, about 23 s, back to the start pose, ready;
#  31.0 s  release and grip again (guiding), hands off 1 s at the same
#          pose, then a 60 deg turn about world x and hands off 5 s (after).
# Run with --tool-out T.yaml to get the tool file.
duration: 42.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # flange at (0.80, 0, 0.70), pointing down
noise: {force: 0.3, torque: 0.01}
true_tool: {mass: 2.7, com: [0.030, -0.020, 0.080]}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 31.0, position: released}
  - {t: 31.3, position: center}
  - {t: 41.5, position: released}
operator:
  - {t: 0.0}
  - {t: 0.5}
  - {t: 0.7, torque: [4.2, -4.2, 0]}
  - {t: 2.3, torque: [4.2, -4.2, 0]}
  - {t: 2.5}
  - {t: 32.5}
  - {t: 32.7, torque: [3, 0, 0]}
  - {t: 36.0, torque: [3, 0, 0]}
  - {t: 36.2}
pendant:
  - {t: 3.0, button: identify}
