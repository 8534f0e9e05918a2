"""C binaries compiled one translation unit at a time, each unit once per build.

The native FMUs of one build (auv_cosim.builder.native, .fmi3, .native_fuzz) share most of their C files byte
for byte: the FMI layer (fmi2_layer.c, fmu_state.c, values.c) and the common pieces (linear3.c,
fin_actuator.c, python_random.c, ...). Compiled whole, each FMU's sources/ compiled them again: the layer alone
is about half of each FMU's compile time. An Objects compiles each .c file into its own object (``cc FLAGS -I
sources -c``) and gives the same object back for the same compiler, flags, file and included headers, so that
the next FMU only compiles what is its own and links. Linking the objects is what the compiler driver does with
the C files given whole, so the binaries compute the same numbers.

What an object depends on is found by name, as the build finds the sources (auv_cosim.builder.native): every
``#include "x.h"`` of the file and, transitively, of the headers found in its folder, whatever the conditionals
around it (more headers than needed only costs a compilation). The system's headers (``<x.h>``) belong to the
compiler, whose path is part of the key.
"""
import hashlib
import re
import subprocess
import tempfile
from pathlib import Path

from auv_cosim.builder.fmus import BuildError

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


class Objects:
    """The object files of one build, in a folder of their own, by what makes them (module docstring)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def key(self, cc, flags, source, include):
        """A digest of the compiler, the flags, the file and every header it includes (looked for as the compiler
        looks for it: in the including file's folder, then in the folder include)."""
        digest = hashlib.sha256("\0".join((str(cc), *flags)).encode())
        pending, seen = [Path(source)], set()
        while pending:
            path = pending.pop()
            if path in seen:
                continue
            seen.add(path)
            text = path.read_bytes()
            digest.update(str(path.name).encode() + b"\0" + hashlib.sha256(text).digest())
            for name in INCLUDE.findall(text.decode(errors="replace")):
                found = next((folder / name for folder in (path.parent, Path(include)) if (folder / name).is_file()),
                             None)
                if found is not None:
                    pending.append(found)
        return digest.hexdigest()

    def compiled(self, cc, flags, source, include):
        """The object of the C file source, compiled with cc, flags and -I include unless already made."""
        output = self.folder / f"{Path(source).stem}-{self.key(cc, flags, source, include)[:24]}.o"
        if not output.is_file():
            partial = output.with_suffix(".partial")
            _run([cc, *flags, "-I", include, "-c", "-o", partial, source], f"compiling {Path(source).name}")
            partial.rename(output)
        return output


def _run(command, what):
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"{what} failed: {result.stderr.strip()}")


def link_binary(sources, output, cc, compile_flags, link_flags, objects=None, extra=()):
    """Compile every .c file of the folder sources and the files extra (each through objects, or a throwaway
    Objects), then link them with link_flags into output; returns output."""
    c_files = [*sorted(Path(sources).glob("*.c")), *map(Path, extra)]
    if objects is None:
        with tempfile.TemporaryDirectory(prefix="auvcosim_objects_") as folder:
            return link_binary(sources, output, cc, compile_flags, link_flags, Objects(folder), extra)
    linked = [objects.compiled(cc, compile_flags, path, sources) for path in c_files]
    _run([cc, "-o", output, *linked, *link_flags], f"linking {Path(output).name}")
    return Path(output)
