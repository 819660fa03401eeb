"""The authors' scene: a headless pybullet client with qibullet's Pepper before a green wall.

A posture is set at once with ``resetJointState`` (no physics stepping, no waiting), and a
render returns the RGB frame with the exact body mask from pybullet's segmentation buffer.
"""

from __future__ import annotations

import contextlib
import io
import math
import pkgutil

import numpy as np

from bodyimage_lite import meshes
from bodyimage_lite.config import ARM, SCENE, ArmConfig, SceneConfig
from bodyimage_lite.simulator import PepperSetupError, quiet_stdout_fd, require_simulator


class PepperScene:
    """One pybullet DIRECT client holding Pepper, the green wall and the bottom camera.

    Several scenes can live side by side: each has its own client.
    """

    def __init__(self, scene: SceneConfig = SCENE, arm: ArmConfig = ARM):
        require_simulator("The simulated scene (PepperScene)")
        with quiet_stdout_fd():  # pybullet prints its build time on import
            import pybullet as pb
            from qibullet import PepperVirtual

        if not meshes.meshes_installed():
            raise PepperSetupError(
                "Pepper's meshes are not installed. Run `bodyimage setup-pepper` "
                "(it shows SoftBank's licence and asks you to accept it)."
            )
        self.pb, self.scene, self.arm = pb, scene, arm
        if scene.renderer not in ("tiny", "egl"):
            raise ValueError(f"renderer must be 'tiny' or 'egl'; got {scene.renderer!r}")
        with quiet_stdout_fd():
            self.client = pb.connect(pb.DIRECT)
            if scene.renderer == "egl":  # before anything is loaded: the plugin only sees later bodies
                plugin = pkgutil.get_loader("eglRenderer").get_filename()
                pb.loadPlugin(plugin, "_eglRendererPlugin", physicsClientId=self.client)
        self.robot = PepperVirtual()
        quat = pb.getQuaternionFromEuler([0.0, 0.0, scene.base_yaw])
        with contextlib.redirect_stdout(io.StringIO()):
            self.robot.loadRobot([0.0, 0.0, 0.0], quat, physicsClientId=self.client)
        self.robot_id = self.robot.getRobotModel()
        shape = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=scene.wall_half_extents,
            rgbaColor=scene.wall_rgba,
            physicsClientId=self.client,
        )
        self.wall_id = pb.createMultiBody(
            baseMass=0,
            baseVisualShapeIndex=shape,
            basePosition=scene.wall_centre,
            physicsClientId=self.client,
        )
        self._joint_index = {name: j.getIndex() for name, j in self.robot.joint_dict.items()}
        self._arm_indices = [self._joint_index[n] for n in arm.joint_names]
        # All joints 0 (fingers untouched), then the head towards the right arm.
        for name, idx in self._joint_index.items():
            if "Finger" not in name and "Thumb" not in name:
                pb.resetJointState(self.robot_id, idx, 0.0, physicsClientId=self.client)
        self._reset("HeadPitch", scene.head_pitch)
        self._reset("HeadYaw", scene.head_yaw)
        self.link_names = {j.getIndex(): lname for lname, j in self.robot.link_dict.items()}
        self.link_names[-1] = "base"
        cam = self.robot.camera_dict[PepperVirtual.ID_CAMERA_BOTTOM]
        self._camera_parent = cam.camera_link.getParentIndex()
        n = scene.near
        self._projection = pb.computeProjectionMatrix(
            left=-math.tan(math.radians(scene.hfov_deg) / 2) * n,
            right=math.tan(math.radians(scene.hfov_deg) / 2) * n,
            bottom=-math.tan(math.radians(scene.vfov_deg) / 2) * n,
            top=math.tan(math.radians(scene.vfov_deg) / 2) * n,
            nearVal=n,
            farVal=scene.far,
            physicsClientId=self.client,
        )
        self._view = self._camera_view()  # fixed unless the head joints are babbled
        self._head_moves = any(j.startswith("Head") for j in arm.joint_names)

    def _reset(self, joint: str, value: float) -> None:
        self.pb.resetJointState(self.robot_id, self._joint_index[joint], value, physicsClientId=self.client)

    def _camera_view(self):
        pos, forward, up = self.camera_frame()
        return self.pb.computeViewMatrix(
            pos.tolist(), (pos + 10 * forward).tolist(), up.tolist(), physicsClientId=self.client
        )

    def set_posture(self, motor) -> None:
        """Set the babbled joints to ``motor`` (n_joints,) radians in ``arm``'s order, at once.

        When the head joints are babbled too (the ``head`` scenario) the camera moves with them.
        """
        m = self.arm.check_motor(motor)
        if m.shape[0] != 1:
            raise ValueError(
                f"set_posture takes one motor state ({self.arm.n_joints},), got {m.shape[0]} of them"
            )
        for idx, value in zip(self._arm_indices, m[0]):
            self.pb.resetJointState(self.robot_id, idx, float(value), physicsClientId=self.client)
        if self._head_moves:
            self._view = self._camera_view()

    def render_segmented(self, light: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Render the current posture.

        ``light``: TinyRenderer's lighting keywords (``lightDirection``, ``lightColor``,
        ``lightAmbientCoeff``, ...) for this frame, or None for pybullet's default light.
        Returns ``rgb`` (240, 320, 3) uint8 and ``seg`` (240, 320) int32: pybullet's
        object-and-link segmentation (objectUid + ((link + 1) << 24), -1 for empty space).
        """
        rgba, seg = self.render_rgba(light)
        return rgba[..., :3], seg

    def render_rgba(self, light: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`render_segmented` with pybullet's 4-byte pixels kept: ``rgba`` (240, 320, 4) uint8.

        Pillow handles 4-byte pixels without repacking them, so the data synthesis works on these.
        """
        pb, s = self.pb, self.scene
        _, _, rgba, _, seg = pb.getCameraImage(
            s.camera_width,
            s.camera_height,
            self._view,
            self._projection,
            renderer=pb.ER_TINY_RENDERER if s.renderer == "tiny" else pb.ER_BULLET_HARDWARE_OPENGL,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self.client,
            **(light or {}),
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(s.camera_height, s.camera_width, 4)
        seg = np.asarray(seg, dtype=np.int32).reshape(s.camera_height, s.camera_width)
        return rgba, seg

    def render(self, motor=None) -> tuple[np.ndarray, np.ndarray]:
        """Render (optionally after setting ``motor``): rgb (240, 320, 3) uint8, body mask (240, 320) bool."""
        if motor is not None:
            self.set_posture(motor)
        rgb, seg = self.render_segmented()
        return rgb, self.object_mask(seg, self.robot_id)

    def object_mask(self, seg: np.ndarray, body_id: int) -> np.ndarray:
        """Pixels of one pybullet body (e.g. a scenario's tool) in a segmentation buffer, bool."""
        return (seg & ((1 << 24) - 1)) == body_id  # empty space (-1) reads 2**24 - 1, never an id

    def camera_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's position, forward and up unit vectors in world coordinates (metres)."""
        state = self.pb.getLinkState(
            self.robot_id, self._camera_parent, computeForwardKinematics=True, physicsClientId=self.client
        )
        rot = np.array(self.pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.asarray(state[4]), rot[:, 0], rot[:, 2]

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of one of Pepper's links, e.g. ``r_hand``."""
        index = {name: i for i, name in self.link_names.items()}[link]
        state = self.pb.getLinkState(
            self.robot_id, index, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.asarray(state[4]), np.array(self.pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)

    def visible_links(self, seg: np.ndarray) -> set[str]:
        """Names of Pepper's links present in a segmentation buffer."""
        body = seg[(seg >= 0) & ((seg & ((1 << 24) - 1)) == self.robot_id)]
        return {self.link_names.get(int(v >> 24) - 1, "?") for v in np.unique(body)}

    def close(self) -> None:
        if self.client is not None:
            self.pb.disconnect(physicsClientId=self.client)
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()
