# The guidance modes of experiment (h), the edges (scripts/edges_experiment.py
# appends this block to config/cell.yaml without its walls): the Cartesian
# `free` mode, then one joint-space mode per joint with that joint alone free
# (config/guidance.md "Joint-space modes"); the pendant's `mode` button steps
# through them, so the scenario h_jointN.yaml (config/scenarios/) presses it N times.
guidance:
  modes:
    - {name: free}
    - {name: j1, space: joint, free: [1, 0, 0, 0, 0, 0]}
    - {name: j2, space: joint, free: [0, 1, 0, 0, 0, 0]}
    - {name: j3, space: joint, free: [0, 0, 1, 0, 0, 0]}
    - {name: j4, space: joint, free: [0, 0, 0, 1, 0, 0]}
    - {name: j5, space: joint, free: [0, 0, 0, 0, 1, 0]}
    - {name: j6, space: joint, free: [0, 0, 0, 0, 0, 1]}
