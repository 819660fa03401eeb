# Colab (or a Python without the kit): this cell installs the kit here; where it is installed it does nothing.
# On Colab it clones the kit from KIT_REPO, your course's copy of the repository (docs/platforms.md).
import importlib.util
import subprocess
import sys
from pathlib import Path

KIT_REPO = "https://github.com/YOUR-COURSE/bodyimage_lite"

if importlib.util.find_spec("bodyimage_lite") is None:
    kit = next((p for p in (Path.cwd(), *Path.cwd().parents) if (p / "kit.py").exists()), None)
    if kit is None:  # the notebook came alone (Colab): fetch the kit beside it
        kit = Path.cwd() / "bodyimage_lite"
        if "YOUR-COURSE" in KIT_REPO:
            raise SystemExit("Set KIT_REPO above to your course's copy of the kit, then run this cell again.")
        subprocess.run(["git", "clone", "--depth", "1", KIT_REPO, str(kit)], check=True)
    subprocess.run([sys.executable, str(kit / "kit.py"), "install-here"], check=True)  # pins for this Python
    sys.path.insert(0, str(kit))
    from bodyimage_lite.pepper import setup_pepper_asking

    setup_pepper_asking(input)  # SoftBank's licence first; then a Python 3.9 for its installer (asked)
