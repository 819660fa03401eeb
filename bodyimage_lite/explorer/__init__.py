"""The motor-space explorer: move the model's joints (Pepper's four arm joints, or six with the
``head`` scenario's HeadYaw and HeadPitch) and see what the network predicts, beside the truth.

- :mod:`.core`: :class:`MotorExplorer`, the logic (posture, predictions, truth, scores, the
  nearest training posture, the two-joint map, sweeps, the worst test samples);
- :mod:`.ui`: its ipywidgets (:meth:`MotorExplorer.widget`);
- :mod:`.truth`: the truth sources (the simulator, or the nearest test sample) and the kit's postures;
- :mod:`.draw`, :mod:`.kinematics`: the pictures and the stick figure's forward kinematics;
- :mod:`.app`: the standalone web app (``make explorer``, Voila);
- :mod:`.renderer`: one simulator for every page of the app (a render server beside Voila);
- :mod:`.memory`: handing a kernel's freed memory back to the system (a server of many pages).

None of them imports torch: the network runs in numpy (:mod:`bodyimage_lite.numpy_net`).
- :mod:`.browser`: driving the app and JupyterLab in headless Chromium (tests and benchmark).

The lessons import :class:`MotorExplorer` from here; a joint's sweep is
:func:`bodyimage_lite.inference.sweep_views`.
"""

from bodyimage_lite.explorer.core import *  # noqa: F403 (the names core.__all__ lists)
from bodyimage_lite.explorer.core import __all__  # noqa: F401
