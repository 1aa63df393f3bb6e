"""Shared fixtures: the FMUs are built once per test session."""
import os

import pytest

import build_fmu
from fmu_src.fmi2_runtime import has_native_runtime


def pytest_report_header(config):
    from fmu_src.c_compiler import find_compiler
    return ("plant doStep: " + ("compiled C (the FMUs' build compiles it; tests/test_plant_native.py "
                                "checks it against the Python step)" if find_compiler()
                                else "the Python step (no C compiler: the compiled one is not built)"))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return build_fmu.build(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(autouse=True)
def _native_runtime_only(request):
    """Tests marked ``native_runtime`` expect fmi2Error statuses, which only the project's
    runtime gives: where the build fell back to pythonfmu's binary (no C compiler), skip."""
    if request.node.get_closest_marker("native_runtime"):
        if not has_native_runtime(request.getfixturevalue("fmus")["plant"]):
            pytest.skip("the FMUs carry pythonfmu's binary (no C compiler at build time)")


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory):
    """The standalone C FMUs (no Python inside), linux64 only; skipped where no C compiler is."""
    from fmu_build.standalone import build_native, have_compiler
    if not have_compiler():
        pytest.skip("no C compiler: the standalone C FMUs cannot be built here")
    return build_native(tmp_path_factory.mktemp("c_fmus"), win64=False)


@pytest.fixture(scope="session")
def wine_prefix(tmp_path_factory) -> str:
    """One scratch wine prefix for the session, booted once (a prefix's first start takes
    about 15 s); the tests that run win64 binaries give it as WINEPREFIX."""
    import shutil
    import subprocess
    prefix = str(tmp_path_factory.mktemp("wineprefix"))
    if shutil.which("wine"):
        env = {"WINEPREFIX": prefix, "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=",
               "PATH": os.environ.get("PATH", "/usr/bin:/bin")}
        if "HOME" in os.environ:
            env["HOME"] = os.environ["HOME"]
        subprocess.run(["wineboot", "-i"] if shutil.which("wineboot") else ["wine", "cmd", "/c", "exit"],
                       env=env, capture_output=True, timeout=300)
    return prefix
