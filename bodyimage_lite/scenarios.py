"""Scenarios beyond the paper: what else enters the image, and whether the motor state predicts it.

- ``paper``: the authors' scene, nothing added.
- ``tool``: a rigid stick (25 cm, orange) held in Pepper's right hand, placed each posture by the
  hand's forward kinematics: predictable from m, so the method should count it as body.
- ``distractor``: a ball and a box between camera and wall at random poses drawn independently of
  the motor state: in view, but unpredictable from m.
- ``lighting``: TinyRenderer's light direction, colour and ambient/diffuse/specular coefficients
  drawn at random per sample: the arm's own appearance changes with something m does not predict.
- ``head``: HeadYaw and HeadPitch babbled too (6 motor dimensions; the camera moves with the
  head), in ranges around the paper's head that keep the arm in view about as often
  (``config.JOINT_RANGES``).

A scenario adds bodies to a :class:`~bodyimage_lite.scene.PepperScene` once (:meth:`Scenario.attach`),
then arranges them for each sample from the sample's random stream (:meth:`Scenario.arrange`),
after the motor state and the background were drawn, so the ``paper`` scenario's data are the
same bytes as before scenarios existed.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from bodyimage_lite.config import ARM, HEAD_ARM, SettingError

SCENARIOS = ("paper", "tool", "distractor", "lighting", "head")
TOOL_LENGTH, TOOL_RADIUS, TOOL_RGBA = 0.25, 0.025, (1.0, 0.45, 0.0, 1.0)


class Scenario:
    """The ``paper`` scenario (nothing added); the base of the others.

    ``objects``: {name: pybullet body id} of the added bodies, whose pixels are foreground in the
    composite but not body in the ground truth; each gets a ``<name>_coverage`` in the data set.
    """

    name = "paper"
    arm = ARM  # the babbled joints
    # What a data set records of the scenario's geometry, so that a cached set of an older
    # geometry is not mistaken for today's (``lesson_setup``); empty for the paper's scene.
    params: ClassVar[dict] = {}

    def __init__(self):
        self.objects: dict[str, list[int]] = {}

    def attach(self, scene) -> None:
        """Create the scenario's bodies in ``scene`` (once)."""

    def arrange(self, scene, motor, rng: np.random.Generator) -> dict | None:
        """Place the bodies for one sample (posture already set); return lighting keywords or None."""
        return None


def _quat_with_z_along(axis) -> list[float]:
    """A quaternion (x, y, z, w) turning the z axis onto ``axis`` (3,)."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return Rotation.from_matrix(np.column_stack([x, np.cross(z, x), z])).as_quat().tolist()


class ToolScenario(Scenario):
    """A stick in the right hand, continuing the forearm beyond the fist."""

    name = "tool"
    params: ClassVar[dict] = {"tool_length": TOOL_LENGTH, "tool_radius": TOOL_RADIUS}

    def attach(self, scene) -> None:
        pb = scene.pb
        shape = pb.createVisualShape(
            pb.GEOM_CYLINDER,
            radius=TOOL_RADIUS,
            length=TOOL_LENGTH,
            rgbaColor=TOOL_RGBA,
            physicsClientId=scene.client,
        )
        self.objects["tool"] = [
            pb.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=scene.client)
        ]

    def arrange(self, scene, motor, rng) -> None:
        pos, rot = scene.link_pose("r_hand")
        along = rot[:, 0]  # the hand's x axis continues the forearm
        centre = pos + along * (0.04 + TOOL_LENGTH / 2)
        scene.pb.resetBasePositionAndOrientation(
            self.objects["tool"][0], centre.tolist(), _quat_with_z_along(along), physicsClientId=scene.client
        )


class DistractorScenario(Scenario):
    """A ball and a box floating in view at random poses, independent of the motor state."""

    name = "distractor"

    def attach(self, scene) -> None:
        pb, c = scene.pb, scene.client
        ball = pb.createVisualShape(
            pb.GEOM_SPHERE, radius=0.06, rgbaColor=(0.2, 0.4, 1.0, 1), physicsClientId=c
        )
        box = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=(0.05, 0.04, 0.06), rgbaColor=(0.9, 0.1, 0.6, 1), physicsClientId=c
        )
        self.objects["distractor"] = [
            pb.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=c)
            for shape in (ball, box)
        ]

    def arrange(self, scene, motor, rng) -> None:
        cam, forward, up = scene.camera_frame()
        right = np.cross(forward, up)
        half_w = np.tan(np.radians(scene.scene.hfov_deg) / 2)
        half_h = np.tan(np.radians(scene.scene.vfov_deg) / 2)
        for body in self.objects["distractor"]:
            depth = rng.uniform(0.35, 0.6)  # between the camera and the wall, where the arm moves
            offset = rng.uniform(-0.8, 0.8, 2) * depth * np.array([half_w, half_h])
            pos = cam + depth * forward + offset[0] * right + offset[1] * up
            quat = scene.pb.getQuaternionFromEuler(rng.uniform(-np.pi, np.pi, 3).tolist())
            scene.pb.resetBasePositionAndOrientation(body, pos.tolist(), quat, physicsClientId=scene.client)


class LightingScenario(Scenario):
    """TinyRenderer's light drawn at random per sample."""

    name = "lighting"

    def arrange(self, scene, motor, rng) -> dict:
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2]) + 0.2  # from above the horizon
        return {
            "lightDirection": (direction / np.linalg.norm(direction)).tolist(),
            "lightColor": rng.uniform(0.5, 1.0, 3).tolist(),
            "lightAmbientCoeff": float(rng.uniform(0.2, 0.8)),
            "lightDiffuseCoeff": float(rng.uniform(0.2, 0.8)),
            "lightSpecularCoeff": float(rng.uniform(0.0, 0.4)),
        }


class HeadScenario(Scenario):
    """The head joints babbled with the arm: 6 motor dimensions, a moving camera."""

    name = "head"
    arm = HEAD_ARM


def make_scenario(name: str = "paper") -> Scenario:
    """``paper`` | ``tool`` | ``distractor`` | ``lighting`` | ``head`` -> a fresh Scenario."""
    kinds = {c.name: c for c in (Scenario, ToolScenario, DistractorScenario, LightingScenario, HeadScenario)}
    if name not in kinds:
        raise SettingError(f"scenario must be one of {', '.join(SCENARIOS)}; got {name!r}", "scenario")
    return kinds[name]()
