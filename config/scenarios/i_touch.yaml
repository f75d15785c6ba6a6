# (i) scan to program, the touch-up: run with --program-in the program that
# config/scenarios/i_scan.yaml recorded and --program-out a new file. The
# operator steps to the program's point 3 (step_fwd four times), takes the
# robot (release, center: guiding), pushes the TCP about 2 cm down and
# towards the cell, lets go and presses touch_up: point 3 alone takes the
# new pose, keeping its move, speed and blend (config/program.md,
# "Touch-up and delete"). Then step_back twice (to point 3's new pose, where
# the robot already is, then to point 2) and step_fwd: the robot stops on
# point 3's new pose.
duration: 16.0
initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]   # where i_scan.yaml starts
noise: {force: 0.05, torque: 0.002}
enabling:
  - {t: 0.0, position: released}
  - {t: 0.3, position: center}
  - {t: 5.5, position: released}
  - {t: 6.0, position: center}
  - {t: 15.5, position: released}
operator:
  - {t: 0.0}
  - {t: 6.5}
  - {t: 6.7, force: [-1.5, 0, -2]}
  - {t: 7.2, force: [-1.5, 0, -2]}
  - {t: 7.4}
pendant:
  - {t: 0.5, button: step_fwd}
  - {t: 1.5, button: step_fwd}
  - {t: 2.5, button: step_fwd}
  - {t: 3.5, button: step_fwd}
  - {t: 9.5, button: touch_up}
  - {t: 10.0, button: step_back}
  - {t: 11.0, button: step_back}
  - {t: 12.5, button: step_fwd}
