"""Copies host/deform.h into the package when it is built, so an installed
`deform` reads the header of the library it was built beside (cffi's ABI
mode: nothing is compiled)."""
import os
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))


class with_header(build_py):
    def run(self):
        super().run()
        src = os.path.join(HERE, "..", "deform.h")
        if not os.path.isfile(src):
            raise SystemExit("deform: ../deform.h not found: install from the libdeform tree (pip install host/python)")
        dst = os.path.join(self.build_lib, "deform")
        os.makedirs(dst, exist_ok=True)
        shutil.copyfile(src, os.path.join(dst, "deform.h"))


setup(cmdclass={"build_py": with_header})
