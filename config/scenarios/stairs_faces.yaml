# The paper's stairs scene (Fig. 9b) with feet on the faces: three steps of 8 cm up, a plateau, three steps down,
# every face inclined at pi/3 (60 deg, the paper's maximum angle), and with `cp_faces: centre` one CP on the middle of
# each face (the station nearest it, moved at most L/4 along f): 6 of the CPs over the obstacle are on a face.
name: stairs_faces
description: stairs-like obstacle, 8 cm rise, faces at pi/3, CPs on the faces (Fig. 9b)
terrain: {type: stairs, start_x: 0.6, rise: 0.08, tread: 0.36, steps_up: 3, plateau: 0.6, steps_down: 3, face_angle_deg: 60}
cp_faces: centre
path:
  - straight: 4.0
u_end: 4.0
du: 0.03
head_u0: 0.0
