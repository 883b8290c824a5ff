# A curvilinear path on flat ground, like Fig. 9a: a left bend of radius 1.2 m (3 segment pitches), then a right
# bend of radius 1.6 m, with clothoid transitions so that the curvature is continuous. f is the first u_end = 3.61 m
# of these pieces (the pieces add up to 4.21 m: f ends inside the right bend, at a
# heading of 27.9 deg); beyond u_end, as everywhere, f continues straight along its last tangent.
name: flat_curve
description: S-shaped curve on flat ground (Fig. 9a)
terrain: {type: flat}
path:
  - straight: 0.4
  - arc: {radius: 1.2, angle_deg: 60, transition: 0.5}   # 0.3 m transitions: tail mean error 5.3 % of L
  - straight: 0.3
  - arc: {radius: 1.6, angle_deg: -45, transition: 0.5}
u_end: 3.61
du: 0.03
head_u0: 0.0
