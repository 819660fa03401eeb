"""The motor-space explorer's logic: a posture, what the network predicts for it, and the truth.

:class:`MotorExplorer` holds a motor state (radians, in the model's joints ``model.config.joints``:
the paper's four arm joints, or six with the ``head`` scenario's HeadYaw and HeadPitch; checked
against their sampling ranges) and answers, for it: the network's four views (image, error, mask,
masked image), the true render and mask (one render per change of posture, cached; the head
joints move its camera), the mask and appearance match, the agreement of the two masks (Fig. 6's
colours), the distance to the nearest training posture, a two-joint map, a joint's sweep and the
worst test postures. :meth:`MotorExplorer.widget` wraps it in ipywidgets
(:mod:`bodyimage_lite.explorer.ui`); the logic here is numpy (Pillow encodes the PNGs, threadpoolctl
holds numpy's BLAS to one thread), tested from Python. The network runs in numpy too
(:mod:`bodyimage_lite.numpy_net`): the explorer's modules import no torch, so a page's kernel holds
none (docs/explorer.md, "Kernels on a shared machine").
"""

from __future__ import annotations

import contextlib
import io
import time
from dataclasses import dataclass, field

import numpy as np
from PIL import Image
from threadpoolctl import ThreadpoolController

from bodyimage_lite.config import ARM, ArmConfig
from bodyimage_lite.explorer import draw
from bodyimage_lite.explorer.truth import (
    NearestPosture,
    NoTruth,
    is_pretrained,
    make_truth,
    pretrained_test_scores,
    pretrained_training_postures,
)
from bodyimage_lite.explorer.ui import ExplorerUI
from bodyimage_lite.explorer.views import (
    MAP_QUANTITIES,
    MIN_ARM_SHARE,
    VIEW_NAMES,
    VIEW_TITLES,
    joint_index,
    sweep_values,
)
from bodyimage_lite.formatting import percent
from bodyimage_lite.masks import body_mask, masked_on_white, pixel_agreement
from bodyimage_lite.metrics import appearance_match, mask_match
from bodyimage_lite.numpy_net import as_numpy_net, predict

# numpy's BLAS (OpenBLAS), found once: finding it on every change would cost milliseconds.
_THREADPOOLS = ThreadpoolController()


@contextlib.contextmanager
def single_thread():
    """Run numpy's matrix products (its BLAS) on one thread for the duration: one 60x80 forward pass
    gains nothing from more, and on a busy machine (a training run beside the notebook, or the other
    pages of a classroom) a thread pool waiting for free cores turns ~10 ms into ~0.5 s."""
    with _THREADPOOLS.limit(limits=1, user_api="blas"):
        yield


@dataclass
class JointMap:
    """A quantity over a grid of two joints, the others held.

    ``x_joint``, ``y_joint`` names; ``x_values`` (nx,), ``y_values`` (ny,) rad; ``motors`` (ny, nx,
    n_joints) the grid's postures; ``values`` (ny, nx): ``quantity`` ("body fraction": share of
    components predicted body; "mask match": IoU against the true mask) at threshold ``threshold``;
    ``held`` the motor state (n_joints,) whose other joints were held; ``arm`` the joints of the
    motor states (the model's). Row 0 is the lowest ``y`` value.
    """

    x_joint: str
    y_joint: str
    x_values: np.ndarray
    y_values: np.ndarray
    motors: np.ndarray
    values: np.ndarray
    quantity: str
    threshold: float
    held: np.ndarray
    e_hat: np.ndarray = field(repr=False, default=None)
    true_mask: np.ndarray = field(repr=False, default=None)
    arm: ArmConfig = field(repr=False, default=ARM)

    def cell_of(self, motor) -> tuple[int, int]:
        """(row, column) of the cell nearest ``motor`` in the two mapped joints."""
        m = self.arm.check_motor(motor)[0]
        col = int(np.argmin(np.abs(self.x_values - m[joint_index(self.x_joint, self.arm)])))
        row = int(np.argmin(np.abs(self.y_values - m[joint_index(self.y_joint, self.arm)])))
        return row, col

    def is_for(self, motor) -> bool:
        """Are the held joints of ``motor`` those of this map?"""
        arm = self.arm
        m = arm.check_motor(motor)[0]
        held = [j for j in range(arm.n_joints) if arm.joint_names[j] not in (self.x_joint, self.y_joint)]
        return bool(np.allclose(m[held], self.held[held], atol=1e-9))

    @property
    def out_of_view(self) -> np.ndarray | None:
        """(ny, nx) bool: cells whose true render shows the arm over less than :data:`MIN_ARM_SHARE` of
        the image (out of view: their mask match rests on a few pixels); None without the truth."""
        if self.true_mask is None:
            return None
        return self.true_mask.mean((2, 3)) < MIN_ARM_SHARE

    def rethreshold(self, threshold: float) -> None:
        """Recompute ``values`` for another T (no new predictions)."""
        self.threshold = float(threshold)
        pred = body_mask(self.e_hat, self.threshold)
        if self.quantity == "body fraction":
            self.values = pred.mean((2, 3, 4))
        else:
            ny, nx = self.values.shape
            flat = mask_match(
                pred.reshape(ny * nx, *pred.shape[2:]),
                self.true_mask.reshape(ny * nx, *self.true_mask.shape[2:]),
            )
            self.values = flat.reshape(ny, nx)


class MotorExplorer:
    """A motor state (radians, in the model's joint order), the network's views of it and the truth.

    ``model``: a trained BodyImageNet (torch; its weights are copied once, into ``net``) or a
    :class:`~bodyimage_lite.numpy_net.NumpyNet` (the app's, read without torch): the explorer predicts
    with ``net``, numpy's forward pass (the same ŝ, ê to within float32 rounding). Its joints
    ``model.config.joints`` (``arm``: names and ranges) are the explorer's: the paper's four
    (RShoulderPitch, RShoulderRoll, RElbowRoll, RElbowYaw), or those and HeadYaw, HeadPitch for a
    ``head`` model, whose truth then renders with the head (the camera) moved. ``threshold``: T for the mask (e_hat <= T is body);
    ``motor``: the start posture (n_joints,) rad (default: the middle of every range, the paper's
    reference [0, 0, 0, 0] in normalised units, i.e. [0, -0.5, 0.5, 0] rad for the four arm joints).

    What it is compared with (each made on first use):

    - ``truth``: "auto" (the simulated scene when Pepper's meshes are installed, else the nearest
      sample of ``test_set``, saying so), a PepperScene, a Dataset, or None (see
      :func:`bodyimage_lite.explorer.truth.make_truth`); ``test_set``: "auto"
      (``data/pepper_test.npz``, or a scenario's ``data/scenarios/<name>_test.npz`` of the model's
      joints, if it exists), a Dataset or None.
    - ``training``: the training postures (N, n_joints) rad for the nearest-posture distance;
      "auto": the shipped model's training set (regenerated, no file needed) when ``model`` is the
      shipped model, else none.
    - ``test_scores``: (postures (N, n_joints) rad, mask match (N,)[, the arm's share of each image
      (N,)]) of this model on a test set, for the "worst test sample": with the shares, only samples
      where the arm covers at least :data:`MIN_ARM_SHARE` of the image are ranked (a few stray pixels
      make an almost empty frame score 0 %); "auto": the shipped model's ``per_sample_metrics.npz``
      when ``model`` is the shipped model, else none.
    """

    def __init__(
        self,
        model,
        threshold: float,
        motor=None,
        error_vmax: float = 0.3,
        scale: int = 3,
        truth="auto",
        test_set="auto",
        training="auto",
        test_scores="auto",
    ):
        self.model = model
        self.net = as_numpy_net(model)
        self.arm = self.net.arm
        self.threshold = float(threshold)
        self.error_vmax = float(error_vmax)
        self.scale = int(scale)
        start = self.arm.denormalise(np.zeros(self.arm.n_joints)) if motor is None else motor
        self.motor = self.arm.check_motor(start)[0].copy()
        self._truth_spec, self._test_set_spec = truth, test_set
        self._training_spec, self._scores_spec = training, test_scores
        self._truth_source = None
        self._nearest = None
        self._scores = None
        self._pretrained = None
        self._cache_key = None
        self._cache = None
        self._truth_key = None
        self._truth = None
        self._worst_rank = -1
        self._empty_rank = -1
        self.joint_map: JointMap | None = None
        self.timings: dict = {}
        self.ui = None
        self._widget = None

    # --- the posture ----------------------------------------------------------------------------
    @property
    def joints(self) -> dict:
        """{joint name: angle in radians} of the current posture."""
        return dict(zip(self.arm.joint_names, self.motor.tolist()))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The model's joints, in the order of a motor state."""
        return self.arm.joint_names

    def joint_index(self, name: str) -> int:
        """The column of joint ``name`` in this explorer's motor state; ValueError listing the
        model's joints if unknown."""
        return joint_index(name, self.arm)

    def set_joint(self, name: str, value: float) -> None:
        """Set one joint (radians). ValueError for an unknown joint or a value outside its range."""
        motor = self.motor.copy()
        motor[self.joint_index(name)] = value
        self._set(motor)

    def set_motor(self, values) -> None:
        """Set every joint: a sequence of n_joints angles (radians, the model's order) or a
        {name: angle} dict.

        A dict may name only some joints; the others keep their angle.
        """
        if isinstance(values, dict):
            motor = self.motor.copy()
            for name, v in values.items():
                motor[self.joint_index(name)] = v
        else:
            motor = values
        self._set(motor)

    def _set(self, motor) -> None:
        self.motor = self.arm.check_motor(motor)[0].copy()  # names the joint and its range if out of it
        if self.ui is not None:
            self.ui.sync()

    def set_threshold(self, threshold: float) -> None:
        if not np.isfinite(threshold) or threshold < 0:
            raise ValueError(f"the threshold T is a predicted error, a number >= 0; got {threshold}")
        self.threshold = float(threshold)
        if self.joint_map is not None:
            self.joint_map.rethreshold(self.threshold)
        if self.ui is not None:
            self.ui.sync_threshold()

    # --- the network ----------------------------------------------------------------------------
    def predict(self, motors) -> tuple[np.ndarray, np.ndarray]:
        """The network's (s_hat, e_hat) at motor states (N, n_joints) rad, each (N, h, w, 3) float32
        (s_hat in [0, 1], e_hat >= 0): numpy's forward pass, on one thread, a few postures at a time."""
        with single_thread():
            return predict(self.net, motors)

    def _predict(self):
        key = tuple(self.motor.tolist())
        if key != self._cache_key:
            t = time.perf_counter()
            s_hat, e_hat = self.predict(self.motor[None])
            self._cache_key, self._cache = key, (s_hat[0], e_hat[0])
            self.timings["predict"] = time.perf_counter() - t
        return self._cache

    def views(self) -> dict:
        """What the network says for the current posture, each (h, w, 3):

        "image" s_hat float32 in [0, 1]; "error" e_hat float32 >= 0; "mask" bool (e_hat <= T, per
        R, G, B component); "masked" s_hat with non-body components white, float in [0, 1].
        """
        s_hat, e_hat = self._predict()
        mask = body_mask(e_hat, self.threshold)
        return {"image": s_hat, "error": e_hat, "mask": mask, "masked": masked_on_white(s_hat, mask)}

    def snapshot(self, motors) -> dict:
        """The four views at each posture of ``motors`` (k, n_joints) rad, for
        :func:`bodyimage_lite.figures.explorer_figure`; the explorer's own posture is put back.
        Returns {"motor" (k, n_joints), "views" (k dicts of :meth:`views`), "threshold", "error_vmax"}."""
        motors = self.arm.check_motor(motors)
        before = self.motor.copy()
        try:
            views = []
            for m in motors:
                self.set_motor(m)
                views.append(self.views())
        finally:
            self.set_motor(before)
        return {"motor": motors, "views": views, "threshold": self.threshold, "error_vmax": self.error_vmax}

    def body_fraction(self) -> float:
        """Fraction of the image's components the mask calls body."""
        return float(self.views()["mask"].mean())

    def error_map(self) -> np.ndarray:
        """The predicted error, mean over R, G, B, through the colour map over [0, error_vmax]: (h, w, 3) uint8."""
        return draw.colourise(self.views()["error"].mean(axis=2), self.error_vmax)

    # --- the truth ------------------------------------------------------------------------------
    @property
    def truth_source(self):
        """The truth source (made on first use): SceneTruth, NearestSampleTruth or NoTruth."""
        if self._truth_source is None:
            size = self.views()["image"].shape[:2]
            self._truth_source = make_truth(self._truth_spec, self._test_set_spec, size, self.arm)
        return self._truth_source

    def truth(self):
        """The :class:`~bodyimage_lite.explorer.truth.Truth` of the current posture (one render per
        posture, cached), or None when there is none (``truth_source.note`` says why)."""
        key = tuple(self.motor.tolist())
        if key != self._truth_key:
            t = time.perf_counter()
            self._truth, self._truth_key = self.truth_source(self.motor), key
            self.timings["truth"] = time.perf_counter() - t
        return self._truth

    def truth_note(self) -> str:
        """ "" when the truth is the simulator's render of this very posture; else what it is instead."""
        tr = self.truth()
        return self.truth_source.note if tr is None else tr.note

    def agreement(self) -> np.ndarray | None:
        """Each pixel's agreement of predicted and true mask (codes of ``masks.AGREEMENT``:
        0 correct (world), 1 correct (body), 2 missed, 3 extra), (h, w) uint8; None without truth."""
        tr = self.truth()
        if tr is None:
            return None
        return pixel_agreement(tr.mask[None], self.views()["mask"][None])[0]

    def scores(self) -> dict | None:
        """The paper's two measures for the current posture against its truth (None without truth):
        "mask_match" (IoU, Eq. 5), "appearance_match", "pred_fraction" (share of components predicted
        body), "true_fraction" (share of pixels that are body). A measure is None where it is
        undefined (:data:`bodyimage_lite.explorer.views.UNDEFINED`): the mask match when both masks
        are empty, the appearance match when they do not overlap (``metrics`` counts both as 1)."""
        tr = self.truth()
        if tr is None:
            return None
        v = self.views()
        clean = tr.clean.astype(np.float32)[None] / 255.0
        true3 = np.broadcast_to(tr.mask[..., None], v["mask"].shape)
        return {
            "mask_match": float(mask_match(v["mask"][None], tr.mask[None])[0])
            if (v["mask"] | true3).any()
            else None,
            "appearance_match": float(
                appearance_match(v["image"][None], clean, v["mask"][None], tr.mask[None])[0]
            )
            if (v["mask"] & true3).any()
            else None,
            "pred_fraction": float(v["mask"].mean()),
            "true_fraction": float(tr.mask.mean()),
        }

    # --- the kit's data -------------------------------------------------------------------------
    def is_pretrained(self) -> bool:
        if self._pretrained is None:
            self._pretrained = is_pretrained(self.net)
        return self._pretrained

    @property
    def nearest_posture(self) -> NearestPosture | None:
        """The training postures' nearest-neighbour search, or None when they are not known."""
        if self._nearest is None:
            spec = self._training_spec
            if isinstance(spec, str) and spec == "auto":
                spec = pretrained_training_postures() if self.is_pretrained() else None
            self._nearest = NearestPosture(spec, arm=self.arm) if spec is not None else False
        return self._nearest or None

    def nearest_training(self) -> tuple[float, int] | None:
        """(distance in radians, index) of the training posture nearest the current one, or None."""
        nearest = self.nearest_posture
        return None if nearest is None else nearest(self.motor)

    @property
    def test_scores(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(test postures (N, n_joints) rad, mask match (N,)) for the worst-sample button, or None."""
        if self._scores is None:
            spec = self._scores_spec
            if isinstance(spec, str) and spec == "auto":
                spec = pretrained_test_scores() if self.is_pretrained() else None
            if spec is not None:
                motors, values, share = (*spec, None)[:3]
                motors, values = self.arm.check_motor(motors), np.asarray(values, np.float64)
                if len(motors) != len(values) or (share is not None and len(share) != len(values)):
                    raise ValueError(f"test_scores: {len(motors)} postures but {len(values)} mask matches")
                order = np.argsort(values, kind="stable")
                empty = order[:0]
                if share is not None:
                    share = np.asarray(share, np.float64)
                    in_view = share[order] >= MIN_ARM_SHARE
                    # (almost) empty frames on their own, least arm first: a few pixels decide their score
                    empty = order[~in_view][np.argsort(share[order[~in_view]], kind="stable")]
                    order = order[in_view]
                spec = (motors, values, order, empty, share)
            self._scores = spec if spec is not None else False
        return self._scores[:2] if self._scores else None

    @property
    def worst_pool(self) -> tuple[int, bool] | None:
        """(how many test samples "worst" ranks, whether only those with the arm covering at least
        :data:`MIN_ARM_SHARE` of the image), or None without test scores."""
        return (len(self._scores[2]), self._scores[4] is not None) if self.test_scores is not None else None

    def worst_test(self, rank: int = 0) -> tuple[int, np.ndarray, float]:
        """The test posture of the ``rank``-th lowest mask match (0: the worst): (index, motor
        (n_joints,) rad, mask match)."""
        if self.test_scores is None:
            raise ValueError(
                "no per-sample test scores for this model: pass test_scores=(postures, mask_match) "
                "(`bodyimage evaluate` writes per_sample_metrics.npz)"
            )
        motors, values, order = self._scores[:3]
        if not len(order):
            raise ValueError(
                f"no test sample shows the arm over at least {percent(MIN_ARM_SHARE, 0)} of the image"
            )
        i = int(order[int(rank) % len(order)])
        return i, motors[i], float(values[i])

    def go_to_worst(self, rank: int | None = None) -> tuple[int, float]:
        """Jump to a worst test posture: ``rank`` (0 the worst), or by default the next one after the
        last jump (the worst first). Returns (test index, its mask match on the test set)."""
        self._worst_rank = self._worst_rank + 1 if rank is None else int(rank)
        i, motor, value = self.worst_test(self._worst_rank)
        self.set_motor(motor)
        return i, value

    @property
    def worst_rank(self) -> int:
        """The rank of the last worst-sample jump (-1: none yet)."""
        return self._worst_rank

    @property
    def empty_frames(self) -> int:
        """How many test samples show the arm over less than :data:`MIN_ARM_SHARE` of the image
        (0 without test scores, or without the arm's share of each image)."""
        return len(self._scores[3]) if self.test_scores is not None else 0

    def go_to_empty(self, rank: int | None = None) -> tuple[int, float, float]:
        """Jump to a test posture whose frame is (almost) empty of arm, the emptiest first (``rank``,
        or by default the next after the last jump): (test index, its mask match, the arm's share
        of the image). They are kept out of "worst": there a few stray pixels decide the score."""
        if not self.empty_frames:
            raise ValueError(
                f"no test sample shows the arm over less than {percent(MIN_ARM_SHARE, 0)} of the image "
                "(or the test scores hold no arm shares)"
            )
        motors, values, _, empty, share = self._scores
        self._empty_rank = self._empty_rank + 1 if rank is None else int(rank)
        i = int(empty[self._empty_rank % len(empty)])
        self.set_motor(motors[i])
        return i, float(values[i]), float(share[i])

    # --- the two-joint map ----------------------------------------------------------------------
    def compute_map(
        self,
        x_joint: str = "RShoulderPitch",
        y_joint: str = "RShoulderRoll",
        steps: int = 13,
        quantity: str = "body fraction",
    ) -> JointMap:
        """``quantity`` over a ``steps`` x ``steps`` grid of two of the model's joints (each over its
        whole range), the others held at the current posture; kept as ``self.joint_map``.

        "body fraction" needs one batch of predictions (a second or so on the 2-core CPU for 13 x 13);
        "mask match" renders every cell too (about 50 ms each), so it needs the simulator's truth.
        """
        ix, iy = self.joint_index(x_joint), self.joint_index(y_joint)
        if ix == iy:
            raise ValueError(f"the map needs two different joints; got {x_joint} twice")
        if quantity not in MAP_QUANTITIES:
            raise ValueError(f"the map shows one of {', '.join(MAP_QUANTITIES)}; got {quantity!r}")
        xs, ys = sweep_values(x_joint, steps, self.arm), sweep_values(y_joint, steps, self.arm)
        motors = np.tile(self.motor, (len(ys), len(xs), 1))
        motors[:, :, ix] = xs[None, :]
        motors[:, :, iy] = ys[:, None]
        flat = motors.reshape(-1, self.arm.n_joints)
        _, e_hat = self.predict(flat)
        true = None
        if quantity == "mask match":
            source = self.truth_source
            if not getattr(source, "kind", None) == "scene":
                raise ValueError("the mask-match map renders each cell: it needs Pepper's simulated scene")
            true = np.stack([source(m).mask for m in flat]).reshape(len(ys), len(xs), *e_hat.shape[1:3])
        jm = JointMap(
            x_joint,
            y_joint,
            xs,
            ys,
            motors,
            np.zeros((len(ys), len(xs))),
            quantity,
            self.threshold,
            self.motor.copy(),
            e_hat=e_hat.reshape(len(ys), len(xs), *e_hat.shape[1:]),
            true_mask=true,
            arm=self.arm,
        )
        jm.rethreshold(self.threshold)
        self.joint_map = jm
        return jm

    def go_to_cell(self, row: int, col: int) -> None:
        """Set the two mapped joints to a cell of ``self.joint_map`` (the others stay)."""
        jm = self.joint_map
        if jm is None:
            raise ValueError("there is no map yet: call compute_map first")
        self.set_motor({jm.x_joint: float(jm.x_values[col]), jm.y_joint: float(jm.y_values[row])})

    # --- pictures -------------------------------------------------------------------------------
    def posture_image(self, size: int = 150) -> np.ndarray:
        """The stick figure of the current posture (three views of the torso frame, not the camera's:
        the camera is drawn where the head joints put it), the nearest training posture faint;
        (size, 3*size, 3) uint8."""
        nearest = self.nearest_training()
        ghost = self.nearest_posture.postures[nearest[1]] if nearest is not None else None
        return draw.stick_figure(self.motor, ghost=ghost, size=size, joints=self.arm.joint_names)

    def panel(self) -> np.ndarray:
        """The four views side by side, upscaled by ``scale`` (nearest), (h*scale, 4*w*scale + gaps, 3) uint8."""
        v = self.views()
        tiles = [
            v["image"],
            np.clip(v["error"] / self.error_vmax, 0, 1),
            v["mask"].astype(np.float32),
            v["masked"],
        ]
        h = tiles[0].shape[0]
        gap = np.ones((h, 2, 3), np.float32)
        strip = np.concatenate([x for t in tiles for x in (t, gap)][:-1], axis=1)  # a gap between tiles
        strip = (np.clip(strip, 0, 1) * 255 + 0.5).astype(np.uint8)
        return np.repeat(np.repeat(strip, self.scale, axis=0), self.scale, axis=1)

    def png(self) -> bytes:
        """:meth:`panel` as PNG bytes (fast settings: no optimisation, low compression)."""
        buf = io.BytesIO()
        Image.fromarray(self.panel()).save(buf, format="PNG", compress_level=1)
        return buf.getvalue()

    def caption(self) -> str:
        angles = ", ".join(f"{n} = {v:+.2f}" for n, v in self.joints.items())
        return f"{angles} rad; T = {self.threshold:.3f}; body: {percent(self.body_fraction())} of components"

    # --- the widget -----------------------------------------------------------------------------
    def widget(self, threshold_slider: bool = True):
        """The explorer in ipywidgets (:class:`bodyimage_lite.explorer.ui.ExplorerUI`): a slider per
        joint and one for T, the network's four views, the truth, the posture, the two-joint map,
        a sweep player and the worst test samples. Every change redraws every panel."""
        self.ui = ExplorerUI(self, threshold_slider=threshold_slider)
        self._widget = self.ui.root
        return self._widget


__all__ = [
    "MAP_QUANTITIES",
    "VIEW_NAMES",
    "VIEW_TITLES",
    "JointMap",
    "MotorExplorer",
    "NoTruth",
    "joint_index",
    "single_thread",
    "sweep_values",
]
