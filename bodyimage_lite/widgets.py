"""The motor-space explorer (lesson 06): ``MotorExplorer(model, threshold).widget()``.

The explorer lives in :mod:`bodyimage_lite.explorer` (logic in ``core``, widgets in ``ui``); this
module keeps the names the lessons import.
"""

from bodyimage_lite.explorer.core import MotorExplorer, single_thread
from bodyimage_lite.explorer.views import VIEW_NAMES, VIEW_TITLES
from bodyimage_lite.inference import sweep_views

__all__ = ["VIEW_NAMES", "VIEW_TITLES", "MotorExplorer", "single_thread", "sweep_views"]
