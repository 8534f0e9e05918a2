"""The FMU state of every native FMU, fuzzed under AddressSanitizer and UndefinedBehaviorSanitizer
(auv_cosim.builder.native_fuzz): a bounded run per FMU from its committed corpus, with no finding and no hang.
Longer campaigns: python -m auv_cosim.builder.native_fuzz --seconds 60."""
import pytest

from auv_cosim.builder import native_fuzz
from auv_cosim.builder.objects import Objects
from tests.native_support import native_folder

SECONDS = 1.0  # of fuzzing per FMU (the monotonic clock; AuvSensors, the slowest, 300 cases), on top of its
# sanitised build (about 1.5 s of CPU)


@pytest.fixture(scope="module")
def sanitised():
    problem = native_fuzz.sanitizer_problem()
    if problem:
        pytest.skip(f"no sanitised build here: {problem}")


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    """The sanitised objects of this process's fuzz targets: the layer they share compiled once."""
    return Objects(tmp_path_factory.mktemp("fuzz_objects"))


@pytest.mark.parametrize("fmu", sorted(native_fuzz.FUZZ_PARAMETERS))
def test_fuzzed_states_give_no_sanitizer_finding_and_no_hang(fmu_dir, sanitised, objects, fmu, tmp_path):
    program = native_fuzz.build_fuzzer(native_folder(fmu_dir) / f"{fmu}.fmu", tmp_path / fmu, objects=objects)
    assert sorted(native_fuzz.corpus_dir(fmu).glob("*.state")), "the committed corpus is missing"
    code, output = native_fuzz.run_fuzzer(program, fmu, native_fuzz.FUZZ_PARAMETERS[fmu][-1], SECONDS, seed=7)
    assert code == 0 and "runtime error" not in output and "AddressSanitizer" not in output, output[-3000:]
    cases, accepted = (int(word) for word in output.split()[1:4:2])
    assert cases > 50 and 0 < accepted < cases, output
