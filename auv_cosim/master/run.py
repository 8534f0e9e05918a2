"""Fixed-step co-simulation master for SSP 1.0 systems of FMI 2.0 co-simulation FMUs.

The system is read by auv_cosim.ssp_format.reader (components, connections with
ssc:LinearTransformation, parameter bindings, DefaultExperiment, the OSP step
annotation); each FMU is run through fmpy's FMU2Slave.

Time grid: t_n = t0 + n h (computed, never accumulated). Result row n holds
the values that belong to t_n: row 0 the outputs after initialisation, row n
the outputs after the n-th step [t_{n-1}, t_n].

Initialisation: every component is instantiated, set up (start and stop
time), enters initialization mode and gets its parameters; then the
components exit initialization mode one after the other in SSD Element order,
each after its inputs were set from the outputs of the components that have
already exited. So a controller placed after the plant computes its first
output from the plant's initial state. Connector values start from the
outputs after initialisation, never from zeros.

Coupling over one step [t_n, t_n+1], components in SSD Element order:
  gauss-seidel (default): before its doStep a component's inputs are set from
      the latest outputs: those at t_n+1 of the components already stepped in
      this step, those at t_n of the others. With the order plant, current,
      reference, controllers and no direct feedthrough this is the ideal sampled
      loop u_n+1 = f(x_n+1, r_n+1), the plant integrated over the step with
      u_n and d_n held.
  jacobi: every component reads the outputs at t_n of all the others, so all
      components could step in parallel; a controller then sees the plant one
      step late (u_n+1 = f(x_n, r_n)).
Multi-rate: a component with its own communication step H = m h (the osp:StepSizeHint of its
ssd:Component, a whole multiple m of the base step h: auv_cosim.master.plan.step_factors) steps once
per period, at the base steps that start at t_0 + k m h, with doStep(t, H), its inputs set there by the
rule above; its outputs after that doStep (those at t + H) are read at the last base step of the period,
in its place in the order, so that rows t .. t + H - h hold its outputs at t (a zero-order hold of its
outputs at its communication points: no row shows a value from after its time) and the components
reading it see the new outputs from t + H on, as in libcosim's fixed-step algorithm (it transfers a
slower simulator's outputs when its period ends). A period that would end after the stop time is not
begun (the outputs stay held), so no FMU steps past the stop time. m = 1 is the single-rate loop.
A connection end receives factor * start + offset (ssc:LinearTransformation).
Integer and Boolean connections pass their value unchanged in the same order, also
before exitInitializationMode (auv_cosim.master.plan.DiscreteWiring); their values
are not recorded.

Results stream: the steps run in chunks of CHUNK rows through a buffer of
CHUNK + 1 rows, so memory stays flat however long the run. Each finished chunk
goes to the recorders: simulate() fills a preallocated table (refused up front
when it would not fit in memory), simulate_to_csv() appends to a temporary file
beside the target and renames it into place at the end, so a CSV is never
truncated or half-written. When an FMU fails mid-run, the rows up to the last
complete step are kept (the CSV is still renamed into place; simulate()'s error
carries them as CosimError.partial) and the error names the component, the
call, the time and the status. A stop signal (SIGINT from Ctrl-C, SIGTERM,
SIGHUP) stops the run the same way (Interrupted): it is only recorded where it
arrives, and acted on after the current chunk or stage of setting up
(auv_cosim.stop_signals), so the rows so far are kept whole, or none at all, and
every temporary file is removed.

Output files are checked before the system is read (recorders.check_output): a
folder, the input .ssp itself (also through a link), a name longer than the file
system allows and, once the columns are known, a CSV larger than the free disk
(recorders.csv_bytes) are refused.

Each run extracts the FMUs once, through auv_cosim.ssp_format.archive's checks, into the process's folder of
kept FMUs (auv_cosim.master.extracted: an FMU of the same bytes is extracted once per process, the folder
removed when it exits), and terminates and frees every instance at the
end, also after an error (not after fmi2Fatal: then no further call is allowed
to that FMU). The FMUs' libraries stay loaded: unloading a pythonfmu library
runs its use-after-free at unload (see auv_cosim/fmi/c/fmi2_status_shim.c).

Modules: errors, slaves (one FMU instance), plan (grid and wiring), stepping (the
loop), recorders (where rows go); this one runs a system through them, and session
runs one system many times on the same instances (through load_slaves, set_up and
run_slaves).
"""
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from auv_cosim.master.errors import CosimError, Interrupted, UnknownSystem
from auv_cosim.master.extracted import EXTRACTED
from auv_cosim.master.plan import OutputGrid, Plan, column_name, grid, outputs_wanted, step_factors
from auv_cosim.master.recorders import RunInfo, TableRecorder, check_output, recorder_for
from auv_cosim.master.fmi3_slave import slave_for
from auv_cosim.master.slaves import Log
from auv_cosim.master.stepping import CHUNK, COUPLINGS, step_chunks
from auv_cosim.stop_signals import StopRequests
from auv_cosim.ssp_format.archive import extract_fmu, extracted_model_description, open_archive
from auv_cosim.ssp_format.reader import SspError, read_ssp
from auv_cosim.ssp_format.edits import edit_system


class EditNote(UserWarning):
    """What edits of a run dropped or converted (auv_cosim.ssp_format.edits), one warning per line."""


def resolve_system(system, fmus_dir="fmus"):
    """Path of the .ssp for a path or a system name (looked up as <fmus_dir>/<name>.ssp)."""
    path = Path(system)
    if path.suffix == ".ssp" or len(path.parts) > 1 or path.is_file():
        return path
    candidate = Path(fmus_dir) / f"{system}.ssp"
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in Path(fmus_dir).glob("*.ssp")) if Path(fmus_dir).is_dir() else []
    listing = ", ".join(known) if known else f"none in {fmus_dir} (run 'auv-cosim build')"
    raise UnknownSystem(f"unknown system {system!r}; known systems: {listing}")



@contextmanager
def edited(path, edits):
    """The system file at path, or with edits (auv_cosim.ssp_format.edits.Edits) a temporary edited copy of it, all
    of them checked first (EditError lists every problem); what they drop or convert is warned as EditNote."""
    if not edits:
        yield path
        return
    folder = Path(tempfile.mkdtemp(prefix="auvcosim_edited_"))
    try:
        result = edit_system(path, edits, folder / f"{path.stem}-edited.ssp")
        for note in result.notes:
            warnings.warn(note, EditNote, stacklevel=3)
        yield result.path
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def simulate(system, stop_time=None, step=None, coupling="gauss-seidel", fmus_dir="fmus", outputs=None,
             progress=False, output_interval=None, edits=None):
    """Co-simulate an SSP system; returns a structured array with "time" then "<component>.<variable>".

    system: path of an .ssp archive or a system name (resolved to <fmus_dir>/<name>.ssp).
    stop_time, step: override the DefaultExperiment stop time and the OSP step annotation.
    outputs: column names (auv_cosim.master.plan.column_name) or fnmatch globs over them to record (default:
    every Real output; "time" is always there); an unknown name or a glob matching nothing is an SspError.
    output_interval: seconds between rows, a whole multiple of the step (auv_cosim.master.plan.OutputGrid:
    rows at start + m * interval and the last one at the stop time; default: every step).
    edits: an auv_cosim.ssp_format.edits.Edits applied to the system first (a user's FMU, start values, an inserted
    FMU), checked before any step.
    A CosimError (an FMU failed) or Interrupted (a stop signal) raised after the start carries the
    rows up to there as .partial.
    """
    recorder = TableRecorder()
    try:
        with StopRequests(), edited(resolve_system(system, fmus_dir), edits) as path:
            _simulate(path, [recorder], stop_time, step, coupling, outputs, progress, output_interval)
    except (CosimError, Interrupted) as error:
        if recorder.table is not None and recorder.rows:
            error.partial = recorder.result()
        raise
    return recorder.result()


def simulate_to_csv(system, path, stop_time=None, step=None, coupling="gauss-seidel", fmus_dir="fmus",
                    outputs=None, progress=False, keep=None, output_interval=None, file_format="csv",
                    edits=None):
    """Co-simulate an SSP system streaming the results to the file at path: a CSV, or with file_format
    "parquet" a Parquet file (auv_cosim.master.recorders.ParquetRecorder); outputs and output_interval as
    for simulate.

    The file appears only complete, or, when an FMU fails or a stop signal arrives mid-run,
    with the rows up to there (the error then says so). A path that is a folder, the system
    file itself, too long a name or a CSV larger than the free disk is refused before the run
    (OutputError). keep: a function of the recorded names giving the columns to return in
    memory too (for a plot); edits as for simulate. Returns (rows written, time of the last row, table of the
    kept columns or None).
    """
    recorders = [recorder_for(path, file_format)]
    if keep is not None:
        recorders.append(TableRecorder(keep))
    try:
        with StopRequests() as stops:
            source = resolve_system(system, fmus_dir)
            check_output(path, [source])
            with edited(source, edits) as run_path:
                _simulate(run_path, recorders, stop_time, step, coupling, outputs, progress, output_interval)
            stops.check("after the last row")
    except CosimError as error:
        if recorders[0].rows:
            raise CosimError(f"{error}; {_where_rows_are(recorders[0], path)}") from None
        raise
    except Interrupted as error:
        if recorders[0].rows:
            raise Interrupted(f"{error}; {_where_rows_are(recorders[0], path)}", error.signum) from None
        raise
    return recorders[0].rows, recorders[0].last_time, recorders[1].result() if keep is not None else None


def _where_rows_are(recorder, path):
    return f"the {recorder.rows} rows up to t = {recorder.last_time!r} are in {path}"


def _extract(structure, workdir, extract=extract_fmu):
    """{FMU path in the archive: folder it was extracted to}, each FMU once, through auv_cosim.ssp_format.archive's
    checks; extract(archive, member, a new folder of workdir, label) gives the folder (default: extracted there;
    EXTRACTED.folder: the process's kept folder of the same bytes, auv_cosim.master.extracted)."""
    unzipped = {}
    with open_archive(structure.path, structure.path.name) as archive:
        for component in structure.components:
            if component.source not in unzipped:
                unzipped[component.source] = extract(archive, component.source, workdir / f"fmu{len(unzipped)}",
                                                     structure.path.name)
    return unzipped


def _simulate(path, recorders, stop_time, step, coupling, outputs, progress, output_interval=None):
    """Run the system file at path, handing the rows to each recorder (open, write per chunk, close or abort)."""
    if coupling not in COUPLINGS:
        raise SspError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
    with StopRequests() as stops:
        structure = read_ssp(path)
        time_grid = grid(structure, stop_time, step)
        rows = OutputGrid(time_grid, output_interval)  # a bad interval is refused before any FMU is extracted
        step_factors(structure, time_grid[1])  # and so is a component step that is no multiple of the base step
        stops.check("while reading the system file")
        workdir = Path(tempfile.mkdtemp(prefix="auvcosim_master_"))
        slaves = []
        log = Log()

        def begin(start, stop):
            for slave in slaves:
                slave.instantiate(log.callbacks)
                set_up(slave, slave.component.parameters, start, stop)
                stops.check(f"while instantiating {slave.label}")

        try:
            unzipped = _extract(structure, workdir, EXTRACTED.folder)
            stops.check("while extracting the FMUs")
            slaves = load_slaves(structure, unzipped, log)
            stops.check("while loading the FMUs")
            run_slaves(structure, slaves, time_grid, recorders, coupling, outputs, progress, begin, rows.interval)
        finally:
            for slave in slaves:
                slave.release()
            shutil.rmtree(workdir, ignore_errors=True)


def load_slaves(structure, unzipped, log):
    """The components as Slaves of their extracted FMUs (not instantiated), every connector and binding checked;
    each FMU's modelDescription.xml read once for all its components."""
    descriptions = {source: extracted_model_description(folder, f"{structure.path.name}: {source}")
                    for source, folder in unzipped.items()}
    slaves = [slave_for(component, unzipped[component.source], log, descriptions[component.source])
              for component in structure.components]
    fed = {(c.end_element, c.end_connector): f"{c.start_element}.{c.start_connector}" for c in structure.connections}
    for slave in slaves:
        slave.siblings = [other for other in slaves if other.source == slave.source]
        slave.check_connectors()
        for parameter in slave.component.parameters:  # every binding checked before any FMU is loaded
            if slave.parameter_variable(parameter).causality == "input" and (slave.name, parameter.name) in fed:
                raise SspError(f"{slave.label}: input {parameter.name!r} is bound ({parameter.origin}) but fed by "
                               f"{fed[(slave.name, parameter.name)]}, which sets it before every step: the bound "
                               "start value would never act")
    return slaves


def set_up(slave, parameters, start, stop):
    """An instantiated (or reset) slave set up for [start, stop], in initialization mode with its parameters."""
    slave.call("fmi2SetupExperiment", slave.fmu.setupExperiment, None, start, stop, t=start)
    slave.call("fmi2EnterInitializationMode", slave.fmu.enterInitializationMode, t=start)
    slave.initialized = True
    for parameter in parameters:
        slave.set_parameter(parameter)


def run_slaves(structure, slaves, time_grid, recorders, coupling, outputs, progress, begin, output_interval=None):
    """One run of loaded slaves over time_grid = (start, h, steps): begin(start, stop) brings every slave
    into initialization mode with its parameters; then the rows (every step, or those of output_interval:
    auv_cosim.master.plan.OutputGrid) go to the recorders. Stop signals are recorded throughout
    (auv_cosim.stop_signals) and acted on between chunks and stages."""
    with StopRequests() as stops:
        _run_recorded(structure, slaves, OutputGrid(time_grid, output_interval), recorders, coupling, outputs,
                      progress, begin, stops)


def _run_recorded(structure, slaves, rows, recorders, coupling, outputs, progress, begin, stops):
    """run_slaves' work on the OutputGrid rows: the recorders opened, fed per chunk, then closed, or closed
    with the complete rows (an FMU failed, a stop signal), or aborted when there are none."""
    start, h, steps = rows.start, rows.h, rows.steps
    opened = []
    written = 0

    def emit(first, values):
        nonlocal written
        positions, row, times = rows.select(first, len(values))
        if row is None:
            return
        chosen = values[positions]
        for recorder in recorders:
            try:
                recorder.write(row, times, chosen)
            except BaseException:
                recorder.broken = True  # its file may hold part of a chunk: never renamed into place
                raise
        written = row + len(chosen)

    try:
        wanted = outputs_wanted(slaves, outputs)
        plan = Plan(structure, slaves, wanted, coupling, h)
        names = [column_name(slaves[i].name, name) for i, name in wanted]
        columns = [plan.columns[entry] for entry in wanted]
        info = RunInfo(structure.name, start, h, start + steps * h, rows.interval, coupling)
        for recorder in recorders:
            recorder.open(names, columns, rows.rows, info)
            opened.append(recorder)
        buffer = np.empty((CHUNK + 1, max(plan.width, 1)))
        stop = start + steps * h
        stops.check("before the run")
        begin(start, stop)
        stops.check("during initialisation")
        _initialise(slaves, plan, buffer, start)
        emit(0, buffer[:1])
        stops.check(f"at t = {start!r}")
        step_chunks(slaves, plan, buffer, start, h, steps, progress, emit, stops)
    except BaseException:
        for recorder in opened:  # keep what was computed before an FMU failed or a stop signal arrived
            if written and not getattr(recorder, "broken", False):
                try:
                    recorder.close()
                    continue
                except Exception:
                    pass
            recorder.abort()
        raise
    else:
        for recorder in opened:
            recorder.close()


def _initialise(slaves, plan, data, t0):
    """Exit initialization in Element order, feeding each component the outputs of those already exited."""
    row = data[0]
    for i, slave in enumerate(slaves):
        ready = [entry for entry in plan.inputs[i] if entry[0] < i]
        if ready:
            values = [row[column] * factor + offset for _, column, _, factor, offset in ready]
            slave.call("fmi2SetReal (inputs before exitInitializationMode)", slave.fmu.setReal,
                       [vr for _, _, vr, _, _ in ready], values, t=t0)
        if plan.discrete is not None:
            _set_discrete_before_exit(slave, i, plan.discrete, t0)
        slave.call("fmi2ExitInitializationMode", slave.fmu.exitInitializationMode, t=t0)
        first, names = plan.blocks[i]
        if names:
            values = slave.fmu.getReal([slave.variables[n].valueReference for n in names])
            row[first:first + len(names)] = values
        if plan.discrete is not None:
            _get_discrete_after_exit(slave, i, plan.discrete)


def _set_discrete_before_exit(slave, i, discrete, t0):
    """Slave i's Integer and Boolean inputs from the components already exited, from the latest slots."""
    latest = discrete.values[discrete.count:]
    for kind, setter in (("Integer", slave.fmu.setInteger), ("Boolean", slave.fmu.setBoolean)):
        ready = [(slot, vr) for source, slot, vr in discrete.inputs[i][kind] if source < i]
        if ready:
            values = [latest[slot] if kind == "Integer" else bool(latest[slot]) for slot, _ in ready]
            slave.call(f"fmi2Set{kind} (inputs before exitInitializationMode)", setter, [vr for _, vr in ready],
                       values, t=t0)


def _get_discrete_after_exit(slave, i, discrete):
    """Slave i's connected Integer and Boolean outputs after exitInitializationMode, into the latest slots."""
    for kind, getter in (("Integer", slave.fmu.getInteger), ("Boolean", slave.fmu.getBoolean)):
        first, names = discrete.blocks[i][kind]
        if names:
            values = getter([slave.variables[n].valueReference for n in names])
            for k, value in enumerate(values):
                discrete.values[discrete.count + first + k] = int(value)
