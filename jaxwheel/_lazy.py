"""Package namespaces whose public names are imported on first use (PEP 562).

A package lists its API as {module: (names, ...)} and calls `attach`; `import
package` then runs none of those modules, and `package.name`, `from package
import name`, `dir(package)` and `from package import *` behave as if each name
were imported in its `__init__.py`.
"""

import importlib
import sys
import types


class _Package(types.ModuleType):
    """A package whose public name is never hidden by the submodule of the same name.

    Importing a submodule sets it as an attribute of its package: without this,
    importing `jaxwheel/simulate.py` would replace the function `jaxwheel.simulate`.
    """

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and name in self.__dict__.get("_module_of", {}):
            return  # the submodule stays in sys.modules; the attribute stays the public name
        super().__setattr__(name, value)


def attach(package: str, api: dict[str, tuple[str, ...]]):
    """(`__getattr__`, `__dir__`, `__all__`) for the package `package` with the public names `api`."""
    module_of = {name: module for module, names in api.items() for name in names}
    namespace = sys.modules[package].__dict__

    def __getattr__(name):
        module = module_of.get(name)
        if module is not None:
            value = getattr(importlib.import_module(f".{module}", package), name)
            namespace[name] = value  # the next lookup is a plain attribute
            return value
        if not name.startswith("_"):  # a subpackage used as an attribute: jaxwheel.sweep.load_sweep(...)
            try:
                return importlib.import_module(f".{name}", package)
            except ModuleNotFoundError as e:
                if e.name != f"{package}.{name}":
                    raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(module_of))

    namespace["_module_of"] = module_of
    sys.modules[package].__class__ = _Package
    return __getattr__, __dir__, tuple(module_of)
