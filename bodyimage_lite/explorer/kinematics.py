"""Forward kinematics of Pepper's right arm, for the explorer's stick figure.

The joint offsets are those of qibullet's ``pepper.urdf`` (torso frame: x forward, y to Pepper's
left, z up; metres), so the figure needs neither pybullet nor Pepper's meshes. A test checks the
points against pybullet's own forward kinematics of the same posture.

A posture is a motor state in some joints' order (the model's: ``model.config.joints``); a joint
it does not name stays where the scene holds it: an arm joint at 0, the head at the paper's
(``SCENE.head_yaw``, ``SCENE.head_pitch``).
"""

from __future__ import annotations

import numpy as np

from bodyimage_lite.config import PAPER_JOINTS, SCENE, arm_for

# pepper.urdf, parent -> child: translation (m), fixed rotation (rpy, rad), joint axis.
SHOULDER = np.array([-0.057, -0.14974, 0.22582])  # torso -> RShoulder (RShoulderPitch about y)
ELBOW = np.array([0.1812, -0.015, 0.00013])  # RBicep -> RElbow, then pitched by -0.157079 (RElbowYaw about x)
ELBOW_PITCH = -0.157079
WRIST = np.array([0.15, 0.0, 0.0])  # RForeArm -> r_wrist (after RElbowRoll about z)
HAND = np.array([0.085, 0.0, 0.0])  # r_wrist -> about the middle of the hand (the URDF's r_hand is at 0.025)
NECK = np.array([-0.038, 0.0, 0.3089])  # torso -> Neck (HeadYaw about z, HeadPitch about y)
CAMERA = np.array([0.09262, 0.0, 0.06177])  # Head -> CameraBottom_frame, pitched down by 0.698132
CAMERA_PITCH = 0.698132
TORSO_HEIGHT = 0.681  # torso frame above the floor: Tibia 0.334 + Hip 0.268 + torso 0.079
LEFT_SHOULDER = SHOULDER * np.array([1.0, -1.0, 1.0])

POINTS = ("shoulder", "elbow", "wrist", "hand")


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def posture(motor, joints=PAPER_JOINTS) -> dict:
    """{joint name: angle (rad)} of a motor state (n_joints,) in the order of ``joints``, checked
    against the sampling ranges, with the paper's four arm joints and the two head joints always
    present (those ``joints`` does not name at the scene's rest values)."""
    m = arm_for(joints).check_motor(motor)[0]
    rest = dict.fromkeys(PAPER_JOINTS, 0.0) | {"HeadYaw": SCENE.head_yaw, "HeadPitch": SCENE.head_pitch}
    return rest | dict(zip(tuple(joints), m.tolist()))


def arm_points(motor, joints=PAPER_JOINTS) -> dict:
    """The right arm's joints for a posture (n_joints,) rad in the order of ``joints`` (default:
    the paper's four), in the torso frame (m).

    Returns {"shoulder", "elbow", "wrist", "hand": (3,) float64}.
    """
    q = posture(motor, joints)
    pitch, roll, elbow_roll, elbow_yaw = (q[j] for j in PAPER_JOINTS)
    r_shoulder = _ry(pitch) @ _rz(roll)
    elbow = SHOULDER + r_shoulder @ ELBOW
    r_elbow = r_shoulder @ _ry(ELBOW_PITCH) @ _rx(elbow_yaw) @ _rz(elbow_roll)
    wrist = elbow + r_elbow @ WRIST
    hand = wrist + r_elbow @ HAND
    return {"shoulder": SHOULDER.copy(), "elbow": elbow, "wrist": wrist, "hand": hand}


def left_arm_points() -> dict:
    """The left arm as the scene holds it (every joint 0: straight forward), torso frame (m)."""
    r = _ry(ELBOW_PITCH)
    elbow = LEFT_SHOULDER + ELBOW * np.array([1.0, -1.0, 1.0])
    wrist = elbow + r @ WRIST
    return {"shoulder": LEFT_SHOULDER.copy(), "elbow": elbow, "wrist": wrist, "hand": wrist + r @ HAND}


def moves_head(joints) -> bool:
    """Do these babbled joints move the head (and so the camera)?"""
    return any(j in ("HeadYaw", "HeadPitch") for j in joints)


def head_angles(motor, joints=PAPER_JOINTS) -> tuple[float, float]:
    """(HeadYaw, HeadPitch) rad of a posture in the order of ``joints`` (the paper's fixed head
    when ``joints`` does not name them)."""
    q = posture(motor, joints)
    return q["HeadYaw"], q["HeadPitch"]


def camera_pose(head_yaw: float = SCENE.head_yaw, head_pitch: float = SCENE.head_pitch):
    """The bottom camera's position (3,) and viewing direction (3,) unit, torso frame, for head
    angles in radians (default: the paper's fixed head)."""
    r_head = _rz(head_yaw) @ _ry(head_pitch)
    position = NECK + r_head @ CAMERA
    forward = r_head @ _ry(CAMERA_PITCH) @ np.array([1.0, 0.0, 0.0])
    return position, forward
