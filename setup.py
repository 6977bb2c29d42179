"""Build hook: put the repository's top-level scene, recipe and policy folders into the wheel.

Everything else about the package is declared in ``pyproject.toml``. The folders stay at the repository's top
level (where readers and the other tools look for them); a wheel carries copies under
``rllabel/_resources/`` that ``rllabel.resources`` finds once installed. Only the files rllabel reads at run
time are copied: the policies folder's own files (``*.pt``, ``*.onnx``, the model cards), never its
``records/`` subfolder of training runs.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
RESOURCES = {  # folder in the repository -> (folder inside rllabel/_resources, file patterns, recurse)
    "assets/mjcf": ("assets/mjcf", ("*.xml", "*.md", "*.png"), True),
    "recipes": ("recipes", ("*.toml", "*.md"), False),
    "policies": ("policies", ("*.pt", "*.onnx", "*.md", "*.json", "*.csv"), False),
}


def copy_resources(dest: Path) -> list[Path]:
    """Copy the resource folders into ``dest`` (``.../rllabel/_resources``); returns the files written."""
    written = []
    for src_name, (dst_name, patterns, recurse) in RESOURCES.items():
        src = ROOT / src_name
        if not src.is_dir():
            continue
        for pattern in patterns:
            for f in sorted(src.rglob(pattern) if recurse else src.glob(pattern)):
                if f.is_file():
                    out = dest / dst_name / f.relative_to(src)
                    out.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(f, out)
                    written.append(out)
    return written


class BuildWithResources(build_py):
    """``build_py`` plus the resource copies (an editable install reads the repository's folders instead)."""

    def run(self):
        super().run()
        if not getattr(self, "editable_mode", False):
            copy_resources(Path(self.build_lib) / "rllabel" / "_resources")


setup(cmdclass={"build_py": BuildWithResources})
