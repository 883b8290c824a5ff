# A stairs-like obstacle (Fig. 9b): three steps up, a plateau, three steps down; every step face is inclined at
# pi/3 from the horizontal (the paper's maximum angle).
name: stairs
description: stairs-like obstacle with faces at pi/3 (Fig. 9b)
terrain: {type: stairs, start_x: 0.6, rise: 0.05, tread: 0.36, steps_up: 3, plateau: 0.6, steps_down: 3, face_angle_deg: 60}
path:
  - straight: 4.0
u_end: 4.0
du: 0.03
head_u0: 0.0
