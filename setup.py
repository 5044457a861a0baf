"""Build hook: stamp the commit the package was built from into ``cases/BUILD_COMMIT``, so an
installed (non-editable) copy reports it in ``landslide-vv --version`` and in result.json
``git_commit``. Everything else is declared in pyproject.toml."""

import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


def _commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("-dirty" if dirty else "")


class BuildPy(build_py):
    def run(self) -> None:
        super().run()
        target = Path(self.build_lib) / "cases" / "BUILD_COMMIT"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(_commit() + "\n")


setup(cmdclass={"build_py": BuildPy})
