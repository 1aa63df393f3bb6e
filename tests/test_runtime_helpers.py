"""The runtime's Python (``fmu_src/fmi2_runtime/fmi2_python_helpers.py``): it finds the slave
class of an unpacked FMU from its resource URI, and turns the slave's exceptions into an FMI
status and a message.  The FMUs carry it in resources/, where their binary runs it from."""
import sys
import zipfile

import pytest

from fmu_src.fmi2_runtime import HELPERS, has_native_runtime
from fmu_src.fmi2_runtime import fmi2_python_helpers as helpers

SLAVE = '''
class Fmi2Slave:
    pass


class Helper:
    pass


class Slave(Fmi2Slave):
    def fmi2_do_step(self, t, h):
        return 0
'''


def _resources(folder, text=SLAVE, stem="my_slave"):
    folder.mkdir(parents=True)
    (folder / "slavemodule.txt").write_text(stem + "\n")
    (folder / f"{stem}.py").write_text(text)
    return folder


def test_load_finds_the_one_slave_class_from_a_file_uri_with_escapes(tmp_path):
    res = _resources(tmp_path / "un packed" / "resources")
    before = set(sys.modules)
    cls, folder = helpers.load(res.as_uri())
    assert "%20" in res.as_uri() and folder == str(res.resolve())
    assert cls.__name__ == "Slave" and cls.__module__.startswith("_fmi2rt_my_slave_")
    assert helpers.load(str(res))[1] == folder                  # a plain path too
    assert not any(m.startswith("my_slave") for m in set(sys.modules) - before)
    assert all(not isinstance(f, helpers.Finder) or f.name == "pythonfmu" for f in sys.meta_path)


def test_the_private_name_differs_by_folder(tmp_path):
    a, _ = helpers.load(_resources(tmp_path / "a").as_uri())
    b, _ = helpers.load(_resources(tmp_path / "b").as_uri())
    assert a is not b and a.__module__ != b.__module__


def test_a_script_without_exactly_one_slave_class_is_refused(tmp_path):
    res = _resources(tmp_path / "r", text="class A:\n    pass\n")
    with pytest.raises(ImportError, match="must define one slave class with fmi2_do_step, not 0"):
        helpers.load(res.as_uri())


class Refusal(Exception):
    def __init__(self, message, fmi_status, logged=False):
        super().__init__(message)
        self.fmi_status, self.logged = fmi_status, logged


def test_describe_gives_the_status_an_exception_carries_and_its_message_unless_logged():
    assert helpers.describe(Refusal("bad value", 3)) == (3, "bad value")
    assert helpers.describe(Refusal("logged before", 2, logged=True)) == (2, "")


def test_describe_gives_fmi2error_with_the_traceback_for_any_other_exception():
    try:
        {}["missing"]
    except KeyError as e:
        status, text = helpers.describe(e)
    assert status == 3 and text.startswith("internal error: Traceback") and "KeyError: 'missing'" in text
    assert helpers.describe(KeyboardInterrupt()) == (3, "interrupted: KeyboardInterrupt")


@pytest.mark.fmu
def test_each_fmu_with_the_projects_runtime_carries_the_helpers_in_its_resources(fmus):
    for role, path in fmus.items():
        if not has_native_runtime(path):
            pytest.skip("the build fell back to pythonfmu's binary")
        with zipfile.ZipFile(path) as z:
            assert z.read("resources/" + HELPERS.name) == HELPERS.read_bytes(), role
            assert z.namelist().count("resources/" + HELPERS.name) == 1
