"""Every figure of the kit: the paper's Figs. 3-7 and the kit's own diagnostics, split by idea.

Each function takes arrays (or plain results) and returns a matplotlib Figure; the one that takes a
model, :func:`architecture_figure`, reads its layer table (``model.layer_table``: one forward pass of
one motor state, for the shapes). No figure trains or imports training. :func:`save_figure` writes one
atomically. The notebooks call them as ``figures.NAME``.

- :mod:`.common`: saving, the image grid, legible fonts, legends, the agreement colours;
- :mod:`.data`: Fig. 3, background statistics, variance maps, images with a zoomed window;
- :mod:`.network`: the architecture, the schedules, losses and errors while training;
- :mod:`.errors`: Fig. 5, mask match against T, the data's ceiling, ê against e*, kNN dispersion;
- :mod:`.scores`: Fig. 4, Fig. 6, the measures' pictures, where masks fail;
- :mod:`.motor_space`: Fig. 7, the explorer's views, sweeps against the truth;
- :mod:`.experiments`: sample efficiency, time to quality, candidates against a baseline.
"""

from bodyimage_lite.figures.common import (
    LESSON_STYLE,
    PROJECTOR_DPI,
    PROJECTOR_MIN_FONT,
    agreement_cmap,
    agreement_legend,
    image_grid,
    legends_below,
    legible,
    projector_png,
    save_figure,
)
from bodyimage_lite.figures.data import (
    background_stats_figure,
    dataset_figure,
    panels_figure,
    variance_maps_figure,
)
from bodyimage_lite.figures.errors import (
    ceiling_figure,
    dispersion_figure,
    error_vs_ceiling_figure,
    histogram_figure,
    threshold_curve_figure,
)
from bodyimage_lite.figures.experiments import (
    comparison_figure,
    error_branch_figure,
    sample_efficiency_figure,
    time_to_quality_figure,
)
from bodyimage_lite.figures.motor_space import (
    explorer_figure,
    posture_truth_figure,
    sweep_figure,
    sweep_truth_figure,
)
from bodyimage_lite.figures.network import (
    architecture_figure,
    error_histograms_figure,
    loss_figure,
    losses_figure,
    progress_figure,
    schedules_figure,
    training_stages_figure,
)
from bodyimage_lite.figures.scores import (
    agreement_figure,
    arm_size_figure,
    components_figure,
    evaluation_figure,
    iou_histogram_figure,
    results_figure,
    where_fail_figure,
)

__all__ = [
    "LESSON_STYLE",
    "PROJECTOR_DPI",
    "PROJECTOR_MIN_FONT",
    "agreement_cmap",
    "agreement_figure",
    "agreement_legend",
    "architecture_figure",
    "arm_size_figure",
    "background_stats_figure",
    "ceiling_figure",
    "comparison_figure",
    "components_figure",
    "dataset_figure",
    "dispersion_figure",
    "error_branch_figure",
    "error_histograms_figure",
    "error_vs_ceiling_figure",
    "evaluation_figure",
    "explorer_figure",
    "histogram_figure",
    "image_grid",
    "iou_histogram_figure",
    "legends_below",
    "legible",
    "loss_figure",
    "losses_figure",
    "panels_figure",
    "posture_truth_figure",
    "progress_figure",
    "projector_png",
    "results_figure",
    "sample_efficiency_figure",
    "save_figure",
    "schedules_figure",
    "sweep_figure",
    "sweep_truth_figure",
    "threshold_curve_figure",
    "time_to_quality_figure",
    "training_stages_figure",
    "variance_maps_figure",
    "where_fail_figure",
]
