# Experiment (j), a finishing pass (config/playback.md "Force points"): run with
# --program-in config/scenarios/j_program.yaml. The tool points down; a table
# 30 mm below the start's TCP (z = 0.795 m), 20 kN/m, friction 0.3. The box
# plays onto the table, presses 15 N along tool z, passes 0.3 m along world y
# pressing, and lifts off. `make run` also plays it on tables of 2 to 200 kN/m
# (the stiffness sweep, scripts/plot_finishing.py).
duration: 12.0
initial_joints: [0, 0, -1.5707963267948966, 0, 1.5707963267948966, 0]   # TCP at (0.797, 0, 0.825), tool z down
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.05, position: center}
  - {t: 11.5, position: released}
pendant:
  - {t: 0.5, button: play}
surfaces:
  - {point: [0.7971, 0, 0.795], normal: [0, 0, 1], stiffness: 20000, friction: 0.3}
