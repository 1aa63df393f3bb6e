"""Shared fixtures: the FMUs are built once per test session."""
import pytest

import build_fmu


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return build_fmu.build(tmp_path_factory.mktemp("fmus"))
