"""Ship the YAML profiles inside the installed package.

``configs/`` stays the one user-facing copy in the repository; building a wheel (or a
non-editable install) copies it into ``pipelines/profiles/`` of the build, so an installed
``drowsy`` finds its profiles wherever it runs. An editable install reads ``configs/``
directly (see ``pipelines.config.profile_dir``).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildWithProfiles(build_py):
    def run(self) -> None:
        super().run()
        src = Path(__file__).resolve().parent / "configs"
        dest = Path(self.build_lib) / "pipelines" / "profiles"
        dest.mkdir(parents=True, exist_ok=True)
        for f in sorted(src.glob("*.yaml")):
            shutil.copyfile(f, dest / f.name)


setup(cmdclass={"build_py": BuildWithProfiles})
