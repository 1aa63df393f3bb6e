"""Shared fixtures: the FMUs are built once per test session."""
import pytest

import build_fmu
from fmu_src.fmi2_runtime import has_native_runtime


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
