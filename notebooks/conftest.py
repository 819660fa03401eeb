"""What pytest collects under notebooks/: only the lessons 0N_name.ipynb, which nbval runs.

Not the student editions (notebooks/student/, made by `make student`), not any other notebook
(a scratch copy, a checkpoint), and never a .py file: the lessons' jupytext sources and the
editions script are not tests.
"""

from __future__ import annotations

import re
from pathlib import Path

LESSON_NOTEBOOK = re.compile(r"^\d\d_[A-Za-z0-9_]+\.ipynb$")


def pytest_ignore_collect(collection_path: Path, config):
    if collection_path.is_dir():
        return True if collection_path.name == "student" else None
    if collection_path.suffix == ".ipynb":
        return None if LESSON_NOTEBOOK.match(collection_path.name) else True
    if collection_path.suffix == ".py" and collection_path.name != "conftest.py":
        return True
    return None
