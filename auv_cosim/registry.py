"""Every FMU of the project, found from its description: the one list the build, the SSD writer, the docs, the
monolithic reference and the tests read.

An FMU is one folder of plant_fmu/ or controller_fmu/ (``common/`` holds shared pieces, no FMU) whose
``fmu.py`` defines its FmuDescription (auv_cosim.fmi.description) and its slave class
``class <Name>(ModelSlave): fmu = <description>``, beside ``model.py`` (the model or law) and ``model.c``
(its C twin). Adding a folder of that form adds the FMU everywhere; nothing else lists FMUs. A module of that form outside these
packages (a user's own controller, say) joins with add_slave_module(name).
"""
import functools
import importlib
import pkgutil

FMU_PACKAGES = ("auv_cosim.plant_fmu", "auv_cosim.controller_fmu")  # plants first, then controllers
_ADDED_MODULES = []  # slave modules outside FMU_PACKAGES, in the order add_slave_module added them


class UnknownFmu(KeyError):
    """A name that is no FMU of the project; the message lists the known ones."""

    def __str__(self):
        return self.args[0]


@functools.lru_cache(maxsize=None)
def fmus():
    """{FMU name: FmuDescription} of every FMU of the project, plants first, each package in module order."""
    found = {}
    for module_name in _project_slave_modules() + _ADDED_MODULES:
        module = importlib.import_module(module_name)
        for description in _descriptions_of(module):
            if description.name in found:
                raise RuntimeError(f"two FMUs are named {description.name!r}: in "
                                   f"{found[description.name].slave.__module__} and {module.__name__}")
            found[description.name] = description
    return found


def component_packages():
    """The names of the component folders of FMU_PACKAGES (every subpackage but ``common``), each package in
    folder order."""
    names = []
    for package_name in FMU_PACKAGES:
        package = importlib.import_module(package_name)
        names += [f"{package_name}.{m.name}" for m in sorted(pkgutil.iter_modules(package.__path__),
                                                              key=lambda m: m.name) if m.ispkg and m.name != "common"]
    return names


def _project_slave_modules():
    """The names of the ``fmu`` modules of the component folders."""
    return [f"{package}.fmu" for package in component_packages()]


def add_slave_module(module_name):
    """Add the FMUs that an importable module outside the project's packages defines, so that the build, the
    SSD writer and the monolithic reference know them; returns their names. The module follows the project's
    form (an FmuDescription and its ModelSlave class) and imports only the standard library and auv_cosim's
    run-time packages, which the build bundles with it."""
    names = [description.name for description in _descriptions_of(importlib.import_module(module_name))]
    if not names:
        raise ValueError(f"module {module_name!r} defines no ModelSlave class: no FMU to add")
    if module_name not in _ADDED_MODULES:
        _ADDED_MODULES.append(module_name)
    fmus.cache_clear()
    try:
        fmus()  # a name clash is refused now, not at the next use
    except RuntimeError:
        _ADDED_MODULES.remove(module_name)
        fmus.cache_clear()
        raise
    return names


def _descriptions_of(module):
    """The FMU descriptions whose slave class the module defines."""
    from auv_cosim.fmi.slave import ModelSlave

    return [value.fmu for value in vars(module).values()
            if isinstance(value, type) and issubclass(value, ModelSlave) and value is not ModelSlave
            and value.__module__ == module.__name__]


def fmu(name):
    """The FmuDescription of the FMU called name."""
    try:
        return fmus()[name]
    except KeyError:
        raise UnknownFmu(f"unknown FMU {name!r}: the project's FMUs are {', '.join(fmus())}") from None


def slave_module(name):
    """The module that defines the FMU's slave class: the script the FMU is built from."""
    return fmu(name).slave.__module__
