"""auv_cosim.builder.objects: a C file shared by the binaries of a build is compiled once, and again whenever
it, a header it includes (directly or through another header) or the flags change."""
import ctypes

from auv_cosim.builder.native import COMPILE_FLAGS, LINK_FLAGS, compiler
from auv_cosim.builder.objects import Objects, link_binary


def _sources(folder, scale, own):
    folder.mkdir()
    (folder / "scale.h").write_text(f"#define SCALE {scale}\n")
    (folder / "shared.h").write_text('#include "scale.h"\ndouble shared(double x);\n')
    (folder / "shared.c").write_text('#include "shared.h"\ndouble shared(double x) { return SCALE * x; }\n')
    (folder / "own.c").write_text('#include "shared.h"\n'
                                  f'__attribute__((visibility("default"))) double value(void) {{ return shared({own}); }}\n')
    return folder


def _value(binary):
    library = ctypes.CDLL(str(binary))
    library.value.restype = ctypes.c_double
    return library.value()


def test_a_shared_file_is_compiled_once_and_again_when_a_header_it_includes_changes(tmp_path):
    objects = Objects(tmp_path / "objects")
    link = lambda name, scale, own: link_binary(_sources(tmp_path / name, scale, own), tmp_path / f"{name}.so",
                                                compiler(), COMPILE_FLAGS, LINK_FLAGS, objects)
    assert _value(link("first", 3, 2)) == 6.0
    assert _value(link("second", 3, 5)) == 15.0  # shared.c as before: its object reused, own.c new
    assert sorted(path.name.split("-")[0] for path in objects.folder.glob("*.o")) == ["own", "own", "shared"]
    assert _value(link("third", 7, 5)) == 35.0  # scale.h, included through shared.h, changed: both recompiled
    assert sorted(path.name.split("-")[0] for path in objects.folder.glob("*.o")) == ["own", "own", "own", "shared",
                                                                                       "shared"]
    key = objects.key(compiler(), COMPILE_FLAGS, tmp_path / "third" / "shared.c", tmp_path / "third")
    assert key != objects.key(compiler(), ("-O0",), tmp_path / "third" / "shared.c", tmp_path / "third")


def test_without_objects_a_binary_is_compiled_whole_in_a_throwaway_folder(tmp_path):
    binary = link_binary(_sources(tmp_path / "sources", 2, 4), tmp_path / "x.so", compiler(), COMPILE_FLAGS,
                         LINK_FLAGS)
    assert _value(binary) == 8.0
    assert sorted(path.name for path in tmp_path.iterdir()) == ["sources", "x.so"]
