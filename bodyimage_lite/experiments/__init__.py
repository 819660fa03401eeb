"""The kit's experiments: questions asked of the method, each a module with one ``run_*`` entry point
(a ``bodyimage`` command), resumable, writing its results and figure into one folder.

- :mod:`.sweep`: the runner the training experiments share: runs (variant x seed x budget) on a
  local process pool or a Ray cluster, each scored and written into its own run folder;
- :mod:`.ablation`: each deviation from the authors' pipeline switched alone, on one budget;
- :mod:`.sample_efficiency`: mask match against the number of babbled samples (lesson 08);
- :mod:`.time_to_quality`: mask match against training time, for several schedules;
- :mod:`.ceiling`: the data's ceiling, the best mask any predictor could reach (no network);
- :mod:`.decomposition`: a model's wrong components split by kind, against the ceiling.

The ablation, sample efficiency and time to quality are sweep definitions; their runs make their data
with :func:`bodyimage_lite.dataset.ensure_dataset` and their models with
:func:`bodyimage_lite.training.train_or_resume`.
"""
