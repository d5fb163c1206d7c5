"""Every name ``grouping`` and ``musclegym`` export lazily resolves, from the module it names."""
import importlib

import pytest

import grouping
import musclegym


@pytest.mark.parametrize("package", [grouping, musclegym], ids=lambda p: p.__name__)
def test_lazy_exports_resolve(package):
    missing = []
    for name, module in package._LAZY.items():
        if not hasattr(importlib.import_module(module), name):
            missing.append(f"{name} (from {module})")
    assert not missing, f"{package.__name__} exports names its modules lack: {', '.join(missing)}"
    for name in package._LAZY:
        assert getattr(package, name) is getattr(importlib.import_module(package._LAZY[name]), name)


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        grouping.nope  # noqa: B018
