"""Desired body postures (eq. 19-29) and intersegment joint targets (eq. 26-31).

Notation: ^A_B R maps Sigma_B coordinates to Sigma_A (transforms.py). The intersegment joint of segment s
(kinematics.py) gives ^{B_{s-1}}_{B_s}R = R_y(beta_s) R_z(gamma_s), i.e. ^{B_s}_{B_{s-1}}R = eq. 26.
"""
import numpy as np

from fcp_common.kinematics import intersegment_rotation


def vertical_in_body(R_world_body: np.ndarray) -> np.ndarray:
    """eq. 20: ^{B_1}e_G, the globally vertical (up) unit vector in Sigma_{B_1}, from the gyro's orientation
    estimate ^G_{B_1}R (3, 3)."""
    return R_world_body.T @ np.array([0.0, 0.0, 1.0])


def tilt_angle(e_G) -> float:
    """eq. 21: theta_tilt = -arctan(^{B_1}e_Gy / ^{B_1}e_Gz) [rad]: minus the roll of the body's lateral axis
    against the global x-y plane (the body rolled by +phi about its x axis gives theta_tilt = -phi)."""
    return float(-np.arctan2(e_G[1], e_G[2]))


def head_rotation(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """eq. 23 as printed: ^{B_1*}_{B_1}R = Z(gamma) Y(beta) X(alpha), each factor the transposed elementary
    rotation; equals (R_x(alpha) R_y(beta) R_z(gamma))^T. (3, 3)."""
    cg, sg = np.cos(gamma), np.sin(gamma)
    cb, sb = np.cos(beta), np.sin(beta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    Z = np.array([[cg, sg, 0.0], [-sg, cg, 0.0], [0.0, 0.0, 1.0]])
    Y = np.array([[cb, 0.0, -sb], [0.0, 1.0, 0.0], [sb, 0.0, cb]])
    X = np.array([[1.0, 0.0, 0.0], [0.0, ca, sa], [0.0, -sa, ca]])
    return Z @ Y @ X


def solve_head_angles(d_body, alpha: float):
    """eq. 24-25: (beta_1*, gamma_1*) such that the forward axis of B_1* points along d_body (3,), the desired
    forward direction ^{B_1}(C_i e_{B_1* x}) expressed in Sigma_{B_1}, given the roll alpha_1* = theta_tilt.

    ^{B_1}_{B_1*}R e_x = R_x(alpha) [cb cg, sg, -sb cg]^T = d, so with w = R_x(alpha)^T d:
    gamma = arcsin(w_y), beta = atan2(-w_z, w_x). Branch: |gamma| <= pi/2 (cos gamma >= 0), the one that keeps
    the body facing forward; beta is the unique atan2 angle for it.
    """
    d = np.asarray(d_body, dtype=float)
    d = d / np.linalg.norm(d)
    ca, sa = np.cos(alpha), np.sin(alpha)
    w = np.array([d[0], ca * d[1] + sa * d[2], -sa * d[1] + ca * d[2]])
    gamma = float(np.arcsin(np.clip(w[1], -1.0, 1.0)))
    beta = float(np.arctan2(-w[2], w[0]))
    return beta, gamma


def head_desired_posture(R_b1_ci: np.ndarray, d_ci, e_G):
    """eq. 20-25: ^{B_1*}_{C_i}R (3, 3) of the head, and (alpha, beta, gamma) of eq. 23.

    R_b1_ci: ^{B_1}_{C_i}R (3, 3) measured (eq. 12 transposed); d_ci: ^{C_i}e_{B_1* x} (3,), eq. 19;
    e_G: ^{B_1}e_G (3,), eq. 20.
    """
    alpha = tilt_angle(e_G)                                   # eq. 21, alpha_1* = theta_tilt
    beta, gamma = solve_head_angles(R_b1_ci @ np.asarray(d_ci, dtype=float), alpha)   # eq. 24-25
    R = head_rotation(alpha, beta, gamma) @ R_b1_ci           # eq. 22
    return R, (alpha, beta, gamma)


def solve_intersegment_rear(w_forward) -> tuple:
    """eq. 27-28: (beta_s*, gamma_s*) that point body B_s along w_forward (3,), the desired forward direction
    expressed in Sigma_{B_{s-1}}, with B_{s-1} held still.

    eq. 27 needs (^{B_s*}_{B_{s-1}}R)^T e_x = first row of eq. 26 = [cb cg, sg, -sb cg] = w, hence
    gamma = arcsin(w_y), beta = atan2(-w_z, w_x); branch |gamma| <= pi/2 (the rear body faces forward).
    """
    w = np.asarray(w_forward, dtype=float)
    w = w / np.linalg.norm(w)
    gamma = float(np.arcsin(np.clip(w[1], -1.0, 1.0)))
    beta = float(np.arctan2(-w[2], w[0]))
    return beta, gamma


def intersegment_targets(R_ci_bs: np.ndarray, d_ci, beta: float, gamma: float, R_fwd_fwdstar=None):
    """eq. 27-28 for s >= 2: (beta_s*, gamma_s*) from ^{C_i}_{B_s}R (3, 3, eq. 12), the tangent ^{C_i}e_{B_s* x}
    (3,, eq. 19) and the present joint angles (beta_s, gamma_s): w = (^{C_i}_{B_s}R ^{B_s}_{B_{s-1}}R)^T d.

    R_fwd_fwdstar: ^{B_{s-1}}_{B_{s-1}*}R (3, 3), the desired posture of the forward body relative to its present
    one (from the forward segment's message). Given, the forward body is "held still" at B_{s-1}* instead of at
    its present posture: w = (^{C_i}_{B_s}R ^{B_s}_{B_{s-1}}R ^{B_{s-1}}_{B_{s-1}*}R)^T d. None: the paper's
    literal reading (the present B_{s-1})."""
    R_ci_prev = R_ci_bs @ intersegment_rotation(beta, gamma)        # ^{C_i}_{B_{s-1}}R
    if R_fwd_fwdstar is not None:
        R_ci_prev = R_ci_prev @ np.asarray(R_fwd_fwdstar, dtype=float)   # ^{C_i}_{B_{s-1}*}R
    return solve_intersegment_rear(R_ci_prev.T @ np.asarray(d_ci, dtype=float))


def rear_desired_posture(R_bs_ci: np.ndarray, beta: float, gamma: float, beta_t: float, gamma_t: float,
                         R_fwd_fwdstar=None):
    """eq. 29: ^{B_s*}_{C_i}R = ^{B_s*}_{B_{s-1}}R ^{B_{s-1}}_{B_s}R ^{B_s}_{C_i}R, (3, 3), from the present
    (beta, gamma) and target (beta_t, gamma_t) joint angles and the measured ^{B_s}_{C_i}R.

    With R_fwd_fwdstar = ^{B_{s-1}}_{B_{s-1}*}R (see intersegment_targets) the target joint turns B_s* from the
    forward body's desired posture: ^{B_s*}_{C_i}R = ^{B_s*}_{B_{s-1}*}R ^{B_{s-1}*}_{B_{s-1}}R ^{B_{s-1}}_{B_s}R
    ^{B_s}_{C_i}R, so that B_s* and B_{s-1}* are related exactly by the joint target (the chain of desired bodies
    is one the 2-DoF joints can take, and the head's levelled roll, eq. 21-23, reaches every B_s*)."""
    R = intersegment_rotation(beta, gamma).T @ R_bs_ci                 # ^{B_{s-1}}_{C_i}R
    if R_fwd_fwdstar is not None:
        R = np.asarray(R_fwd_fwdstar, dtype=float).T @ R               # ^{B_{s-1}*}_{C_i}R
    return intersegment_rotation(beta_t, gamma_t) @ R


def solve_intersegment_head(w_rear) -> tuple:
    """eq. 30-31 for s = 2: (beta_2*, gamma_2*) that point the head B_1 along w_rear (3,), the head's desired
    forward direction expressed in Sigma_{B_2}, with B_2 held still.

    With the joint of kinematics.py the head's axis seen from B_2 is ^{B_2}_{B_1}R e_x = first COLUMN of eq. 26
    = [cb cg, -cb sg, sb] (eq. 31 read with ^{B_1*}_{B_2}R = eq. 30 transposed: as printed, eq. 30/31 would
    turn the head the wrong way, see README). Hence beta = arcsin(w_z), gamma = atan2(-w_y, w_x); branch
    |beta| <= pi/2 (the head faces forward).
    """
    w = np.asarray(w_rear, dtype=float)
    w = w / np.linalg.norm(w)
    beta = float(np.arcsin(np.clip(w[2], -1.0, 1.0)))
    gamma = float(np.arctan2(-w[1], w[0]))
    return beta, gamma


def roll_rotation(alpha: float) -> np.ndarray:
    """R_x(alpha) (3, 3): the first factor of eq. 23, transposed: ^{B}_{B'}R of the body B' that is B rolled by alpha
    about its own x axis (alpha = theta_tilt of eq. 21 levels its lateral axis)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def desired_body_in_body(R_bs_ci: np.ndarray, p_ci, R_bstar_ci: np.ndarray, x4) -> np.ndarray:
    """^{B_s}T_{B_s*} (4, 4): the desired body of eq. 18 seen from the present one, from the measured CP frame
    (^{B_s}_{C_i}R, ^{B_s}P_{C_i}) and the desired one (^{B_s*}_{C_i}R, x_4* = ^{B_s*}P_{C_i}):
    ^{B_s}_{B_s*}R = ^{B_s}_{C_i}R (^{B_s*}_{C_i}R)^T, ^{B_s}P_{B_s*} = ^{B_s}P_{C_i} - ^{B_s}_{B_s*}R x_4*."""
    R = np.asarray(R_bs_ci, dtype=float) @ np.asarray(R_bstar_ci, dtype=float).T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(p_ci, dtype=float) - R @ np.asarray(x4, dtype=float)
    return T


def stance_foot_target(R_bstar_ci: np.ndarray, p_ci_bstar) -> np.ndarray:
    """eq. 18: x_4* = ^{B_s*}P_{C_i} = -^{B_s*}_{C_i}R ^{C_i}P_{B_s*}, (3,) in Sigma_{B_s}."""
    return -R_bstar_ci @ np.asarray(p_ci_bstar, dtype=float)
