# A short straight walk on flat ground: the test scenario.
name: straight
description: straight line on flat ground
terrain: {type: flat}
path:
  - straight: 1.2
u_end: 1.2          # f on [0, u_end] [m]; the walk completes when the tail's u(S, t) reaches u_end
du: 0.04            # delta_u of eq. 16 [m/s]
head_u0: 0.0        # u(1, 0); the rest of the robot starts on the straight lead-in behind f(0)
