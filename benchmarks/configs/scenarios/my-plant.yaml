name: my-plant
description: the paper plant, switching 4x slower, a 10x larger exosystem state, |d| <= 2
env:
  disturbance_amplitude: 2.0
plant:
  Pi: [[-0.5, 0.5], [0.225, -0.225]]
  sigma0: [0.4, 9.8]
