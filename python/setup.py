# The build behind pyproject.toml: CMake builds the target occ4d_python of the repository one level
# up (the same build as `cmake --build build --target occ4d_python`) and the wheel gets the module
# and its stubs (occ4d.pyi).
#
#   OCC4D_CMAKE_BUILD_DIR  CMake build directory (default: under setuptools' build/); setuptools'
#                          own build files and the egg-info go there too, out of the source tree
#   CMAKE_ARGS             more CMake options, e.g. "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
#   CMAKE_BUILD_PARALLEL_LEVEL  compile jobs (default: the CPU count)
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BUILD_DIR = os.environ.get("OCC4D_CMAKE_BUILD_DIR")


def project_version():
    text = open(os.path.join(ROOT, "CMakeLists.txt")).read()
    return re.search(r"project\(occ4d VERSION ([0-9.]+)", text).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build_dir = os.path.abspath(BUILD_DIR or os.path.join(self.build_temp, "cmake"))
        configure = ["cmake", "-S", ROOT, "-B", build_dir, "-DCMAKE_BUILD_TYPE=Release",
                     "-DOCC4D_BUILD_TESTS=OFF", "-DOCC4D_BUILD_TOOLS=OFF", "-DOCC4D_BUILD_PYTHON=ON",
                     "-DPYTHON_EXECUTABLE=" + sys.executable]
        subprocess.check_call(configure + shlex.split(os.environ.get("CMAKE_ARGS", "")))
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(os.cpu_count() or 1)
        subprocess.check_call(["cmake", "--build", build_dir, "--target", "occ4d_python", "-j", jobs])
        built = glob.glob(os.path.join(build_dir, "python", "occ4d*.so"))
        if len(built) != 1:
            raise RuntimeError("expected one occ4d module in %s/python, found %s" % (build_dir, built))
        dest = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        shutil.copyfile(built[0], dest)
        shutil.copyfile(os.path.join(HERE, "occ4d.pyi"), os.path.join(os.path.dirname(dest), "occ4d.pyi"))


options = {}
if BUILD_DIR:
    options = {"build": {"build_base": os.path.join(BUILD_DIR, "setuptools")},
               "egg_info": {"egg_base": BUILD_DIR}}
    os.makedirs(BUILD_DIR, exist_ok=True)

setup(version=project_version(), ext_modules=[Extension("occ4d", sources=[])],
      cmdclass={"build_ext": CMakeBuild}, options=options, zip_safe=False)
