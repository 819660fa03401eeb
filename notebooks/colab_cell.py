# Colab (or a Python without the kit): this cell installs the kit here, keeping the runtime's own packages
# where the kit supports their versions, and asks for SoftBank's licence while Pepper's meshes are missing.
# Where the kit and the meshes are installed it does nothing. KIT_REPO, your course's copy of the kit, is
# set for every lesson at once by `make colab REPO=owner/name` (docs/teaching.md).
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
        if not (kit / "kit.py").exists():
            subprocess.run(["git", "clone", "--depth", "1", KIT_REPO, str(kit)], check=True)
    loaded = ",".join(sorted({name.split(".")[0] for name in sys.modules}))  # for the restart note
    if subprocess.run([sys.executable, str(kit / "kit.py"), "install-here", "--imported", loaded]).returncode:
        raise SystemExit("The kit could not be installed: the reason is above.")
    sys.path.insert(0, str(kit))
from bodyimage_lite.meshes import offer_meshes

offer_meshes(input)  # while the meshes are missing: SoftBank's licence in full, then y/N (asked again)
