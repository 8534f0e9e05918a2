"""The licence texts every FMU ships in documentation/licenses/ (FMI 2.0's documentation folder, laid out as
FMI 3.0 names it), and where they come from.

- auv-cosim's own (MIT): LICENSE at the top of a clone, in an installed wheel's .dist-info/licenses/;
- the FMI 2.0 headers' (2-clause BSD, Modelica Association): auv_cosim/fmi/c/LICENSE.txt beside the headers, which
  every FMU binary is compiled with (the native FMUs also ship them as sources);
- the FMI 3.0 headers' (2-clause BSD, Modelica Association): auv_cosim/fmi/c/LICENSE-fmi3.txt, in the FMI 3.0 FMUs
  (auv_cosim.builder.fmi3), which are compiled with them and ship them as sources;
- pythonfmu's (MIT), in the FMUs pythonfmu builds: they carry its Python package and its binary.
"""
import importlib.metadata
import importlib.resources
from pathlib import Path

LICENSE_FOLDER = "documentation/licenses"
PROJECT_DISTRIBUTION = "auv-cosim"


def _distribution_licence(name):
    """The text of the LICENSE at the top of an installed distribution's metadata (.dist-info/licenses/LICENSE,
    or .dist-info/LICENSE from older tools), or None."""
    try:
        files = importlib.metadata.distribution(name).files or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.parts[0].endswith(".dist-info") and tuple(file.parts[1:]) in (("licenses", "LICENSE"), ("LICENSE",)):
            return file.read_text(encoding="utf-8")
    return None


def project_licence():
    """auv-cosim's LICENSE: the installed wheel's, else the clone's."""
    text = _distribution_licence(PROJECT_DISTRIBUTION)
    clone = Path(__file__).resolve().parents[2] / "LICENSE"
    if text is None and clone.is_file():
        text = clone.read_text(encoding="utf-8")
    if text is None:
        raise FileNotFoundError("the project's LICENSE is neither in the installed package's metadata nor at the top of "
                         "the clone")
    return text


def fmi_headers_licence():
    """The licence of the FMI 2.0 headers (auv_cosim/fmi/c/LICENSE.txt)."""
    return (importlib.resources.files("auv_cosim.fmi") / "c" / "LICENSE.txt").read_text(encoding="utf-8")


def fmi3_headers_licence():
    """The licence of the FMI 3.0 headers (auv_cosim/fmi/c/LICENSE-fmi3.txt)."""
    return (importlib.resources.files("auv_cosim.fmi") / "c" / "LICENSE-fmi3.txt").read_text(encoding="utf-8")


def licence_entries(pythonfmu, fmi3=False):
    """{archive name: text} of the licences an FMU ships; pythonfmu: the FMU is built by pythonfmu; fmi3: an
    FMI 3.0 FMU (it ships the FMI 3.0 headers too)."""
    entries = {f"{LICENSE_FOLDER}/auv-cosim-MIT.txt": project_licence(),
               f"{LICENSE_FOLDER}/fmi2-headers-BSD-2-Clause.txt": fmi_headers_licence()}
    if fmi3:
        entries[f"{LICENSE_FOLDER}/fmi3-headers-BSD-2-Clause.txt"] = fmi3_headers_licence()
    if pythonfmu:
        text = _distribution_licence("pythonfmu")
        if text is None:
            raise FileNotFoundError("pythonfmu's licence is not in its installed metadata")
        entries[f"{LICENSE_FOLDER}/pythonfmu-MIT.txt"] = text
    return entries
