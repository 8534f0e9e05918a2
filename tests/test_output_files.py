"""Results files: the output interval, the chosen columns, Parquet, and the CSV values formatted in C.

References: the rows of an interval are those of the run at every step (the master's own full-resolution
rows, read back from its CSV), their times the closed form start + m interval (fmpy's); Parquet's numbers
are the CSV's read back with Python's float (which reads repr's text exactly); the C formatter's text is
Python's repr (David Gay's shortest round-trip), value for value, on random bit patterns and edge cases.
"""
import csv
import ctypes
import importlib.metadata
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies

import auv_cosim.master.recorders as recorders
from auv_cosim.cli import main
from auv_cosim.master import simulate, simulate_to_csv
from auv_cosim.ssp_format.reader import SspError
from tests.native_support import native_folder

SYSTEM = "auv-fast2-sta-fins"
STEP = 1e-3  # [s] the system's step
STOP = 1.05  # [s] a short run that the interval below does not divide


def run(capsys, fmu_dir, out, *options, stop=STOP):
    """`auv-cosim run --native SYSTEM` with options: (exit code, stderr)."""
    code = main(["run", SYSTEM, "--native", "--fmus", str(fmu_dir), "--stop-time", repr(stop), "--out", str(out),
                 *options])
    return code, capsys.readouterr().err


def read_csv(path):
    """(header, rows as lists of text) of a CSV."""
    with open(path, newline="") as handle:
        lines = list(csv.reader(handle))
    return lines[0], lines[1:]


@pytest.fixture(scope="module")
def full(fmu_dir, tmp_path_factory):
    """The CSV of the run at every step (header, rows of text), by the default writer."""
    native_folder(fmu_dir)
    path = tmp_path_factory.mktemp("full") / "full.csv"
    assert main(["run", SYSTEM, "--native", "--fmus", str(fmu_dir), "--stop-time", repr(STOP), "--out",
                 str(path)]) == 0
    return path


def test_rows_at_multiples_of_the_interval_and_the_last_at_the_stop_time(fmu_dir, full, tmp_path, capsys):
    header, rows = read_csv(full)
    code, err = run(capsys, fmu_dir, tmp_path / "sparse.csv", "--output-interval", "0.1")
    assert code == 0, err
    sparse_header, sparse = read_csv(tmp_path / "sparse.csv")
    assert sparse_header == header
    steps = [100 * m for m in range(11)] + [1050]  # 0.1 s = 100 steps; 1.05 s is no multiple of 0.1 s
    assert [float(row[0]) for row in sparse] == [m * 0.1 for m in range(11)] + [STOP]
    assert [row[1:] for row in sparse] == [rows[n][1:] for n in steps]
    table = simulate(native_folder(fmu_dir) / f"{SYSTEM}.ssp", stop_time=STOP, output_interval=0.1)
    assert table["time"].tolist() == [m * 0.1 for m in range(11)] + [STOP]
    assert [[repr(float(table[name][k])) for name in header[1:]] for k in range(len(steps))] == [row[1:] for row in sparse]


def test_an_interval_that_is_no_multiple_of_the_step_is_refused_by_name(fmu_dir, tmp_path, capsys):
    code, err = run(capsys, fmu_dir, tmp_path / "never.csv", "--output-interval", "0.0015")
    assert code == 2
    assert err.strip() == ("auv-cosim run: output interval 0.0015 s is not a whole multiple of the communication "
                           "step 0.001 s (1.5 steps): choose a multiple of the step")
    assert not (tmp_path / "never.csv").exists()
    with pytest.raises(SspError, match="output interval 0.0005 s is not a whole multiple"):
        simulate(native_folder(fmu_dir) / f"{SYSTEM}.ssp", stop_time=0.01, output_interval=0.0005)


def test_outputs_choose_columns_by_name_and_glob_and_refuse_unknown_ones(fmu_dir, full, tmp_path, capsys):
    header, rows = read_csv(full)
    code, err = run(capsys, fmu_dir, tmp_path / "some.csv", "--outputs", "plant.*", "steering.u", "time", "plant.z")
    assert code == 0, err
    chosen_header, chosen = read_csv(tmp_path / "some.csv")
    plant = [name for name in header if name.startswith("plant.")]
    assert len(plant) > 5 and chosen_header == ["time", *plant, "steering.u"]
    columns = [header.index(name) for name in chosen_header]
    assert chosen == [[row[k] for k in columns] for row in rows]
    code, err = run(capsys, fmu_dir, tmp_path / "never.csv", "--outputs", "plant.psii")
    assert code == 2 and err.count("\n") == 1 and "plant.psii" in err and "close matches: plant.psi" in err
    code, err = run(capsys, fmu_dir, tmp_path / "never.csv", "--outputs", "plnt.*")
    assert code == 2 and "output pattern 'plnt.*' matches no output" in err
    assert not (tmp_path / "never.csv").exists()


def test_parquet_reads_back_as_the_csv_bit_for_bit_with_its_metadata(fmu_dir, full, tmp_path, capsys, monkeypatch):
    import pyarrow
    import pyarrow.parquet

    header, rows = read_csv(full)
    monkeypatch.setattr(recorders, "ROW_GROUP_VALUES", 300 * len(header))  # 300 rows a group: four groups
    code, err = run(capsys, fmu_dir, tmp_path / "run.parquet", "--format", "parquet")
    assert code == 0, err
    written = pyarrow.parquet.ParquetFile(tmp_path / "run.parquet")
    assert written.metadata.num_row_groups == 4 and written.metadata.num_rows == len(rows) == 1051
    table = written.read()
    assert table.column_names == header and all(t == pyarrow.float64() for t in table.schema.types)
    numbers = np.column_stack([table[name].to_numpy() for name in header])
    expected = np.array([[float(text) for text in row] for row in rows])
    assert np.array_equal(numbers.view(np.uint64), expected.view(np.uint64))
    meta = {k.decode(): v.decode() for k, v in written.metadata.metadata.items() if k.startswith(b"auv_cosim.")}
    assert meta == {"auv_cosim.system": SYSTEM, "auv_cosim.start_time": "0.0", "auv_cosim.step": repr(STEP),
                    "auv_cosim.stop_time": repr(STOP), "auv_cosim.output_interval": repr(STEP),
                    "auv_cosim.coupling": "gauss-seidel", "auv_cosim.version": importlib.metadata.version("auv-cosim")}


def test_the_default_csv_is_the_python_writers_bytes(fmu_dir, full, tmp_path, monkeypatch):
    """The C formatter against the writer in Python (repr of every value), on a whole run."""
    assert recorders._csv_rows() is not None  # gcc is required by the FMU build, so the C writer is used
    monkeypatch.setattr(recorders, "_CSV_ROWS", None)
    assert recorders._csv_rows() is None
    simulate_to_csv(native_folder(fmu_dir) / f"{SYSTEM}.ssp", tmp_path / "python.csv", stop_time=STOP)
    assert (tmp_path / "python.csv").read_bytes() == full.read_bytes()


def c_text(values):
    """The C formatter's text of each value: the time column of a block without other columns."""
    times = np.ascontiguousarray(values, dtype=np.float64)
    text = ctypes.create_string_buffer(len(times) * recorders.VALUE_BYTES)
    size = recorders.format_rows(times, times.reshape(-1, 1), np.zeros(0, dtype=np.int64), text)
    return text.raw[:size].decode("ascii")


def repr_text(values):
    """The same lines from Python's repr."""
    return "".join([repr(x) + "\n" for x in values])


def edge_cases():
    """Powers of two (whose lower rounding boundary is closer) and their neighbours, powers of ten, the
    limits of repr's positional range, whole numbers around 2^53, subnormals, zeros and non-finite values."""
    twos = [math.ldexp(1.0, k) for k in range(-1074, 1024)]
    near = [math.nextafter(x, d) for x in twos for d in (0.0, math.inf)]
    tens = [10.0**k for k in range(-323, 309)] + [float(f"1e{k}") for k in range(-323, 309)]
    limits = [1e16, 9999999999999998.0, 1e16 + 2, 1e-4, 1e-5, 0.0001, 0.00011, 9.999999999999999e-05, 123.0, 0.1,
              0.3, 1 / 3, 2.0**53 - 1, 2.0**53, 2.0**53 + 2, 5e-324, 2.2250738585072014e-308,
              2.225073858507201e-308, 1.7976931348623157e308, 0.0, math.inf, math.nan]
    whole = [float(n) for n in range(-1000, 1000)]
    cases = twos + near + tens + limits + whole
    return cases + [-x for x in cases]


def test_the_c_formatter_writes_what_repr_writes_on_edge_cases():
    assert recorders._csv_rows() is not None
    values = edge_cases()
    assert c_text(values).split("\n") == repr_text(values).split("\n")


def test_the_c_formatter_writes_what_repr_writes_on_random_bit_patterns():
    """A million doubles of uniformly random bits (every exponent, NaNs with payloads and sign)."""
    assert recorders._csv_rows() is not None
    values = np.random.default_rng(20261223).integers(0, 2**64, 1_000_000, dtype=np.uint64).view(np.float64).tolist()
    texts, expected = c_text(values), repr_text(values)
    if texts != expected:
        wrong = [(a, b) for a, b in zip(texts.split("\n"), expected.split("\n")) if a != b]
        pytest.fail(f"{len(wrong)} values differ from repr, e.g. (C, repr): {wrong[:5]}")


@settings(max_examples=50, deadline=None)
@given(strategies.lists(strategies.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=2000))
def test_the_c_formatter_writes_what_repr_writes_on_hypothesis_floats(values):
    assert c_text(values) == repr_text(values)


def test_the_cached_powers_are_the_nearest_64_bit_significands():
    """Against exact rationals: 10^k / 2^e within half a unit of f, and f a 64-bit normalised significand."""
    from fractions import Fraction

    significands, exponents = recorders.cached_powers()
    for i, (f, e) in enumerate(zip(significands, exponents)):
        exact = Fraction(10) ** (recorders.POWERS_FIRST + i * recorders.POWERS_STEP) / Fraction(2) ** e
        assert 2**63 <= f < 2**64 and abs(exact - f) < Fraction(1, 2)



def test_sweep_traces_take_the_same_options_as_run(fmu_dir, tmp_path):
    """A kept trace with an interval, a glob and Parquet holds what simulate gives with the same options."""
    import pyarrow.parquet

    from auv_cosim.study.sweep.campaign import Traces, sweep
    from auv_cosim.study.sweep.spec import SweepError

    archive = native_folder(fmu_dir) / f"{SYSTEM}.ssp"
    traces = Traces(0.1, ("plant.ps*", "steering.u"), "parquet")
    with pytest.raises(SweepError, match="output interval 0.0015 s is not a whole multiple"):
        sweep(archive, stop_time=STOP, metrics=["none"], out=tmp_path / "never", keep_traces=1, workers=1,
              progress=False, traces=Traces(0.0015))
    sweep(archive, stop_time=STOP, metrics=["none"], out=tmp_path / "sweep", keep_traces=1, workers=1,
          progress=False, traces=traces)
    trace = pyarrow.parquet.read_table(tmp_path / "sweep" / "traces" / f"{SYSTEM}-run000000.parquet")
    expected = simulate(archive, stop_time=STOP, outputs=traces.outputs, output_interval=0.1)
    assert trace.column_names == list(expected.dtype.names) == ["time", "plant.psi", "steering.u"]
    assert all(np.array_equal(trace[name].to_numpy(), expected[name]) for name in expected.dtype.names)
