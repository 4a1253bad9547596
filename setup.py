"""Build hook: ship studies/ and validation/ inside the wheel without a second copy.

The scenes stay at ``studies/<name>.toml`` and the validation cases at
``validation/<case>.py``, the paths the README and users' scripts use.  ``build_py``
copies them into the built package as ``splitgel/_data/studies`` and
``splitgel/_data/validation``, where :mod:`splitgel.shipped` finds them.  An editable
install builds nothing: :mod:`splitgel.shipped` then reads the checkout itself.
Everything else about the project is in ``pyproject.toml``.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent

#: source folder -> file patterns shipped from it (keep in step with MANIFEST.in)
SHIPPED = {"studies": ("*.toml", "*.msh"), "validation": ("*.py",)}


class BuildPyWithData(build_py):
    """``build_py`` that also copies the shipped studies and validation files."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for folder, patterns in SHIPPED.items():
            target = Path(self.build_lib) / "splitgel" / "_data" / folder
            self.mkpath(str(target))
            for pattern in patterns:
                for src in sorted((HERE / folder).glob(pattern)):
                    self.copy_file(str(src), str(target / src.name))


# setuptools' build backend executes this file as __main__; the tests import it for the hook
if __name__ == "__main__":
    setup(cmdclass={"build_py": BuildPyWithData})
