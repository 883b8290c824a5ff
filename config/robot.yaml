# fcp_walker robot description: the one source of truth for the URDF (fcp_sim_bridge.urdf), the control core
# (fcp_segment) and the planner. SI units, REP-103 body frames (x forward, y left, z up); the body frame
# Sigma_{B_s} has its origin at the centre of body s.
#
# Table 1 of Takahashi & Inagaki: 10 segments, 30.5 kg a segment, joint max torque 500 N*m, position servo with
# proportional gain 1.0 (pybullet POSITION_CONTROL positionGain), foot friction 2.0.
#
# Dimensions are not given in the paper; they are chosen here (see README, "What the paper left open"):
#   segment pitch L = 0.40 m (body centre to body centre when straight); the 2-DoF intersegment joint sits
#   half-way, L/2 behind the forward body's centre and L/2 ahead of the rear body's centre.
#   Leg: hip at (0, +-0.10, 0); coxa 0.06 m (yaw about z), femur 0.28 m and tibia 0.32 m (two pitch joints).
#   Nominal stance: body centre 0.22 m above the ground, foot 0.32 m to the side of the body axis.
#
# Reachable area (the set used by the FCP automaton's mode 2 -> 3 test and by the planner):
#   |x_foot - x_hip| <= reach_x = 0.40 m in the body frame, lateral distance from the hip 0.08 .. 0.42 m,
#   height -0.34 .. -0.02 m below the hip, and inside the leg's workspace with 2 % margin on the knee.
# Overlap check (asserted in test/test_core_kinematics.py): a CP under the rear of one foot's area (x = -0.40 + m)
# is inside the next segment's area (x = -0.40 + m + L <= 0.40), i.e. 2 reach_x = 0.80 m > L = 0.40 m:
# every foot's area overlaps the areas of the feet before and after by 2 reach_x - L = 0.40 m. On the outer side
# of a bend of radius R the CPs are (1 + foot_lateral / R) L apart (0.51 m at R = 1.2 m), still well inside 0.80 m:
# the rest is the budget for the lag that the FCP wave builds up from tail to head.
segments: 10
segment_pitch: 0.40
body:
  length: 0.26
  width: 0.20
  height: 0.08
  mass: 25.0            # body box; segment total = body + 2 legs + intersegment link = 30.5 kg
intersegment:
  link_mass: 0.5        # the small link between the yaw and pitch axes
  yaw_limit: 0.9        # |gamma_s| [rad]
  pitch_limit: 1.0      # |beta_s| [rad]
leg:
  hip_y: 0.10           # |y| of the hip (coxa yaw axis) in the body frame
  coxa: 0.06
  femur: 0.28
  tibia: 0.32
  link_masses: [0.6, 1.2, 0.7]   # coxa, femur, tibia (+ foot) [kg]; 2.5 kg a leg
  foot_radius: 0.003    # the foot is a small sphere: the "foot point" is its centre. Small, like the paper's rod
                        # foot: the sphere is rigid on the tibia, so holding its centre while the tibia turns
                        # (~0.4 rad a stance) makes it spin on the ground, i.e. slide by r * angle (6 mm at
                        # r = 15 mm, 1.2 mm at 3 mm; README "Stance slip")
  # joint limits [rad]: coxa yaw, femur pitch (+ lifts the leg), tibia pitch (knee, <= 0 keeps it above)
  limits: [[-1.3, 1.3], [-1.2, 1.5], [-2.9, -0.05]]
  knee: up              # IK branch: the knee above the line hip -> foot
servo:
  max_torque: 500.0     # N*m, every joint (Table 1)
  position_gain: 1.0    # Table 1 "Proportional 1.0"
  velocity_gain: 0.0    # Table 1 "Derivative 0"
  max_velocity: 8.0     # rad/s, joint speed cap of the servo
foot_pad:               # compliant foot sole (rubber pad) along the contact normal, a spring and a damper. Rigid
  stiffness: 300000.0   # contacts under stiff position servos are statically indeterminate: mm errors decide
  damping: 4500.0       # which feet carry the body (rigid: a fifth of the stance ticks carried nothing). 1 mm at
                        # 300 N; damping about critical for a foot's share of the robot (~15 kg). README "Stance slip"
friction:
  foot: 2.0             # Table 1
  ground: 1.0           # pybullet multiplies the two coefficients
stance:
  body_height: 0.22     # body centre above the ground [m]
  foot_lateral: 0.32    # foot centre from the body axis [m]
reach:
  reach_x: 0.40
  lateral_min: 0.08
  lateral_max: 0.42
  z_min: -0.34
  z_max: -0.02
  knee_margin: 0.02
gait:
  p_up: [0.08, 0.30, -0.10]    # P_up in the body frame (left leg; y mirrored for the right) [m]
  swing_speed: 0.8             # foot target speed in modes 1 and 3 [m/s]
  clearance: 0.06              # mode 3 first moves over the CP at this height, then descends
  p_up_tolerance: 0.015        # mode 1 -> 2 when the foot is this close to P_up [m]
  touch_force: 15.0            # mode 3 -> 4 when the foot's normal force exceeds this [N]
  press_depth: 0.08            # mode 3 target goes on this far below the CP until touch-down [m] (ground search)
  landing_zone: 0.02           # the last part of mode 3, from this height above the CP down, is slow ...
  landing_speed: 0.1           # ... at this foot target speed [m/s] (a soft touch-down for a stiff servo)
  forward_reference: level     # eq. 27-31: the neighbour body is "held still" rolled level about its own x axis
                               # (not at its present roll): legs and joint targets describe one posture, levelled
                               # like the head's (README "Roll"); `present` is the paper's literal reading
  stance_ramp: 0.05            # [s] a new stance foot's command goes from where the foot stands to x_4* (eq. 18) over
                               # this time (not in the paper); 0: at once, as eq. 18 reads (README "The touch-down's
                               # step": 0.05 s meets the flat goals of position mean and landing max and helps the
                               # stairs; on the faces it gives what 0 gives, within the seeds' spread)
  desired_direction: chain     # eq. 19's desired direction d: f's tangent turned (plan view) and tilted (vertically)
                               # so that neighbouring bodies' joints meet where f's curvature or slope changes
                               # (fcp_segment.desired_direction; README "Bodies
                               # that fit the chain"); `tangent`: f's tangent, as eq. 19 reads
  chain_turn_weight: 0.03      # `chain`: the bodies' turns solve the joints' closure in the least-squares sense with
                               # this weight on the turns (0 < w <= 10): 0.03 leaves gaps of at most 0.9 mm on
                               # flat_curve with turns of at most 3.5 deg; larger: smaller turns, wider gaps
  body_spacing: fit            # u(s, t) of eq. 15-16: the head on eq. 16, every body behind it moved along f so that
                               # its front joint point meets its forward body's rear one (fcp_common.schedule;
                               # README "Bodies spaced to fit the chain"); `arc`: eq. 16 as printed, the bodies one
                               # pitch of arc length apart (on a bend the chain is shorter than that). Active
                               # joints only: --intersegment passive (pure FCP, ref. [6]) uses eq. 16
  head_perception: registered  # the head's stance CP frame (eq. 8-13) takes the perceived C_{i+1}, C_{i+2} shifted so
                               # that the perceived C_i meets the loaded foot on it: the plan's shape anchored on the
                               # foot (README "The head's frame"); `absolute`: the perceived CPs as seen
virtual_spring:                # anti-slip countermeasure of Sec. 4.1 (bridge)
  distance: 0.03
  stiffness: 30000.0
  max_force: 300.0
imu:
  position: [0.0, 0.0, 0.045]  # on top of the head body
perception:                    # assumption 5: what segments 1 and 2 see (the bridge simulates the sensor)
  cps_per_leg: 3               # the next CPs on each head leg's side after the CP it holds or last held (2 .. 3)
  range: 2.0                   # [m] a CP farther than this from the perceiving body's centre is not seen
  # Gaussian noise on the seen positions is a run option: the bridge's perception_noise / perception_seed
