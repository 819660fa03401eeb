"""The motor-space explorer: move Pepper's four joints and watch what the network predicts.

:class:`MotorExplorer` holds the logic (a motor state in radians, checked against the paper's
sampling ranges, and the four views the network gives for it); :meth:`MotorExplorer.widget`
wraps it in ipywidgets sliders and one image. An update is a single ``predict`` call on one
motor state plus a PNG encode of a 4-panel strip, a few tens of milliseconds on a laptop CPU.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
from PIL import Image

from .config import ARM
from .figures import masked_on_white
from .inference import predict

VIEW_NAMES = ("image", "error", "mask", "masked")


@contextlib.contextmanager
def single_thread():
    """Run torch on one thread for the duration: one 60x80 forward pass gains nothing from more,
    and on a busy machine (a training run beside the notebook) a thread pool waiting for free cores
    turns ~10 ms into ~0.5 s."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


VIEW_TITLES = {
    "image": "predicted image ŝ",
    "error": "predicted error ê (0 to {vmax:g})",
    "mask": "mask ê ≤ T",
    "masked": "masked prediction",
}


class MotorExplorer:
    """A motor state (radians, paper joint order) and the network's views of it.

    ``model``: a trained BodyImageNet; ``threshold``: T for the mask (e_hat <= T is body);
    ``motor``: the start posture (default: the middle of every range, the paper's reference
    [0, 0, 0, 0] in normalised units, i.e. [0, -0.5, 0.5, 0] rad).
    """

    def __init__(self, model, threshold: float, motor=None, error_vmax: float = 0.3, scale: int = 3):
        self.model = model
        self.threshold = float(threshold)
        self.error_vmax = float(error_vmax)
        self.scale = int(scale)
        start = ARM.denormalise(np.zeros(ARM.n_joints)) if motor is None else motor
        self.motor = ARM.check_motor(start)[0].copy()
        self._cache_key = None
        self._cache = None
        self._widget = None

    # --- the logic ----------------------------------------------------------------------------
    @property
    def joints(self) -> dict:
        """{joint name: angle in radians} of the current posture."""
        return dict(zip(ARM.joint_names, self.motor.tolist()))

    def set_joint(self, name: str, value: float) -> None:
        """Set one joint (radians). ValueError for an unknown joint or a value outside its range."""
        if name not in ARM.joint_names:
            raise ValueError(
                f"there is no joint {name!r}; Pepper's babbled joints are {', '.join(ARM.joint_names)}"
            )
        motor = self.motor.copy()
        motor[ARM.joint_names.index(name)] = value
        self.motor = ARM.check_motor(motor)[0]  # names the joint and its range if out of it
        self._sync_sliders()

    def set_motor(self, values) -> None:
        """Set all four joints: a sequence of 4 angles (radians, paper order) or a {name: angle} dict.

        A dict may name only some joints; the others keep their angle.
        """
        if isinstance(values, dict):
            motor = self.motor.copy()
            for name, v in values.items():
                if name not in ARM.joint_names:
                    raise ValueError(
                        f"there is no joint {name!r}; Pepper's babbled joints are "
                        f"{', '.join(ARM.joint_names)}"
                    )
                motor[ARM.joint_names.index(name)] = v
        else:
            motor = values
        self.motor = ARM.check_motor(motor)[0]
        self._sync_sliders()

    def set_threshold(self, threshold: float) -> None:
        if not np.isfinite(threshold) or threshold < 0:
            raise ValueError(f"the threshold T is a predicted error, a number >= 0; got {threshold}")
        self.threshold = float(threshold)

    def _predict(self):
        key = tuple(self.motor.tolist())
        if key != self._cache_key:
            with single_thread():
                s_hat, e_hat = predict(self.model, self.motor[None])
            self._cache_key, self._cache = key, (s_hat[0], e_hat[0])
        return self._cache

    def views(self) -> dict:
        """What the student sees for the current posture, each (h, w, 3):

        "image" s_hat float32 in [0, 1]; "error" e_hat float32 >= 0; "mask" bool (e_hat <= T, per
        R, G, B component); "masked" s_hat with non-body components white, float in [0, 1].
        """
        s_hat, e_hat = self._predict()
        mask = e_hat <= self.threshold
        return {"image": s_hat, "error": e_hat, "mask": mask, "masked": masked_on_white(s_hat, mask)}

    def body_fraction(self) -> float:
        """Fraction of the image's components the mask calls body."""
        return float(self.views()["mask"].mean())

    def panel(self) -> np.ndarray:
        """The four views side by side, upscaled by ``scale`` (nearest), (h*scale, 4*w*scale + gaps, 3) uint8."""
        v = self.views()
        tiles = [
            v["image"],
            np.clip(v["error"] / self.error_vmax, 0, 1),
            v["mask"].astype(np.float32),
            v["masked"],
        ]
        h, w = tiles[0].shape[:2]
        gap = np.ones((h, 2, 3), np.float32)
        strip = np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], axis=1)
        strip = (np.clip(strip, 0, 1) * 255 + 0.5).astype(np.uint8)
        return np.repeat(np.repeat(strip, self.scale, axis=0), self.scale, axis=1)

    def png(self) -> bytes:
        """:meth:`panel` as PNG bytes (fast settings: no optimisation, low compression)."""
        buf = io.BytesIO()
        Image.fromarray(self.panel()).save(buf, format="PNG", compress_level=1)
        return buf.getvalue()

    def caption(self) -> str:
        angles = ", ".join(f"{n} = {v:+.2f}" for n, v in self.joints.items())
        return f"{angles} rad; T = {self.threshold:.3f}; body: {self.body_fraction():.1%} of components"

    # --- the widget -----------------------------------------------------------------------------
    def widget(self, threshold_slider: bool = True):
        """ipywidgets: one FloatSlider per joint (radians, within its sampling range), optionally
        one for T, a title row and the 4-panel image; every change redraws the image."""
        import ipywidgets as W

        self.sliders = {}
        for name, (lo, hi), value in zip(ARM.joint_names, ARM.joint_ranges, self.motor):
            s = W.FloatSlider(
                value=float(value),
                min=lo,
                max=hi,
                step=0.01,
                description=name,
                readout_format=".2f",
                continuous_update=True,
                style={"description_width": "120px"},
                layout=W.Layout(width="420px"),
            )
            s.observe(self._on_slider, names="value")
            self.sliders[name] = s
        controls = list(self.sliders.values())
        if threshold_slider:
            self.t_slider = W.FloatSlider(
                value=self.threshold,
                min=0.0,
                max=max(0.5, 2 * self.threshold),
                step=0.002,
                description="threshold T",
                readout_format=".3f",
                style={"description_width": "120px"},
                layout=W.Layout(width="420px"),
            )
            self.t_slider.observe(self._on_threshold, names="value")
            controls.append(self.t_slider)
        w = self.views()["image"].shape[1] * self.scale
        titles = "".join(
            f"<div style='width:{w + 2 * self.scale}px;text-align:center;font-size:12px'>"
            f"{VIEW_TITLES[n].format(vmax=self.error_vmax)}</div>"
            for n in VIEW_NAMES
        )
        self.title = W.HTML(f"<div style='display:flex'>{titles}</div>")
        self.image = W.Image(value=self.png(), format="png")
        self.label = W.Label(self.caption())
        self._widget = W.VBox([W.VBox(controls), self.title, self.image, self.label])
        return self._widget

    def _refresh(self) -> None:
        if self._widget is not None:
            self.image.value = self.png()
            self.label.value = self.caption()

    def _on_slider(self, change) -> None:
        name = change["owner"].description
        motor = self.motor.copy()
        motor[ARM.joint_names.index(name)] = change["new"]
        self.motor = ARM.check_motor(motor)[0]
        self._refresh()

    def _on_threshold(self, change) -> None:
        self.set_threshold(change["new"])
        self._refresh()

    def _sync_sliders(self) -> None:
        """After set_joint / set_motor: move the sliders (which redraws), or redraw directly."""
        if self._widget is None:
            return
        for name, value in self.joints.items():
            s = self.sliders[name]
            if abs(s.value - value) > 1e-12:
                s.value = value
        self._refresh()


def sweep_views(model, joint: str, n_steps: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The motor states (n_steps, 4) rad of one joint's sweep from the reference posture, and
    s_hat, e_hat (n_steps, h, w, 3) for them (the numbers behind one pair of rows of Fig. 7)."""
    if joint not in ARM.joint_names:
        raise ValueError(
            f"there is no joint {joint!r}; Pepper's babbled joints are {', '.join(ARM.joint_names)}"
        )
    unit = np.zeros((n_steps, ARM.n_joints))
    unit[:, ARM.joint_names.index(joint)] = np.linspace(-1, 1, n_steps)
    motor = ARM.denormalise(unit)
    s_hat, e_hat = predict(model, motor)
    return motor, s_hat, e_hat
