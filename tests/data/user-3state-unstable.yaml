# A 3-state, 2-mode user plant on which the `ism` of main ignores the actuator (issue 18, item 3).
# Mode 1 is stable (poles -0.02, -2.5 +- 0.87j), mode 2 open-loop unstable (0.1 +- 0.37j, -0.4);
# the steady-state inputs for y_h = 30 are small (4.2 and 1.6), so the task itself fits u_max = 100:
# jump-lq does not saturate (peak |u| 44 on validation seeds). W, V, C_d's shape, E_d, Pi, sigma0, y_h: the paper's.
name: user-3state-unstable
description: 3-state 2-mode user plant, mode 2 open-loop unstable, u_max 100 (issue 18 item 3)
env:
  u_max: 100.0
plant:
  A: [[[-0.02, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, -1.0, -3.0]],
      [[0.2, 1.0, 0.0], [-0.2, 0.1, 1.0], [0.05, 0.0, -0.5]]]
  B: [[[0.0], [0.0], [1.0]], [[0.0], [0.5], [1.0]]]
  C: [[[0.1], [0.0], [1.0]], [[0.5], [0.1], [0.5]]]
  C_d: [[0.2], [0.0], [0.5]]
  D: [[[1.0, 0.0, 0.0]], [[1.0, 0.5, 0.0]]]
  D_d: [[1.0, 0.0, 0.0]]
  x0: [30.0, -5.0, 10.0]
