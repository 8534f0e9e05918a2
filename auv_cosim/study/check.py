"""`auv-cosim check PATH.fmu --plane steering|diving`: does a user's controller steer the NPS AUV II within its
fins, under every current, with the plant's uncertainty? An answer a CI job can act on.

The scenario matrix (SCENARIOS, chosen with --scenarios as names or fnmatch patterns): the fin-limited vehicle
of the -fins systems (fin actuator on: 0.349 rad, 0.52 rad/s, 0.1 s lag; each paper current scaled to a 0.175
rad peak) under each AUV current (slow, fast1, fast2), with each form of the plant's hydrodynamic uncertainty
p (UNCERTAINTIES): nominal (p = 0), every coefficient 20 % up (p = 0.2) or down (p = -0.2), and each scaled by
(1 + 0.2 U(-1, 1)) drawn with the fixed seeds 1 and 2; the manoeuvres are the Reference's of those systems (the
heading's sinusoid, the depth steps shaped within the fins). Base system: the native auv-<current>-sta-fins
(fmus/native), the user's FMU in place of the plane's controller (auv_cosim.ssp_format.edits: connectors by name or
--map CONNECTOR=VARIABLE, start values --set VARIABLE=VALUE, both in the user's FMU's own names), the other
plane keeping its STA-SMC. 15 runs of 100 s at 1 ms (--stop-time shortens them), on the sweep engine's Dask
workers (auv_cosim.study.sweep.engine).

The criteria (CRITERIA; every limit can be changed with --limit NAME=VALUE), each measured after the report's
transient (t >= 5 s, auv_cosim.study.run_metrics.plane_metrics):
    tracking_rms     RMS of the tracking error: <= 0.0175 rad (1 deg) steering, <= 0.1 m diving (what every
                     -fins controller achieves, README "The finding")
    u_max            max |u| commanded: <= the fin limit, 0.349 rad (20 deg)
    time_on_stop     share of the time |u| is at or beyond the fin limit: <= 0.2
    u_variation      total variation of u per second: <= 1.04 rad/s, twice the fin's rate limit
    settling         diving only: the longest depth settling time beyond the reference's own (2 % band,
                     auv_cosim.study.run_metrics.depth_settling): <= 5 s; not judged (passes, says so) when no
                     depth step within the run is followed by the reference settling (a short --stop-time)
    finite           every recorded output finite (no NaN, no inf): 1
    fmi              the run ends without an FMI error (its message names the call and the time): 1
The FMU's own checks (scenario "fmu"): fmpy's validate_fmu finds nothing; the FMI 2.0 calling sequence
(auv_cosim.fmi.calling_sequence, FMI 2.0.4 section 4.2.4) probed on fresh instances: every call of PROBED in
a state of PROBE_STATES where the table forbids it must return fmi2Error (plain pythonfmu FMUs check no state
and fail this); where the FMU declares canGetAndSetFMUstate, 50 steps after a restored state repeat the 50
after it was saved, bit for bit; and determinism: the first scenario run twice gives the same table.

--waive NAME (repeatable) reports a failing self-check without failing the check (JUnit: skipped): a pythonfmu
FMU cannot pass calling_sequence (pythonfmu checks no state) nor validate_fmu (it lists no InitialUnknowns).

Exit code: 0 when every criterion of every scenario and every self-check pass (or are waived), 1 when one
fails, 2 for bad input (the FMU, an edit, a scenario, a limit, a waiver; checked before any run).
"""
import fnmatch
import functools
import hashlib
import math
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from auv_cosim.master.recorders import check_out_folder, record_written, refuse_foreign
from auv_cosim.ssp_format.edits import Edits, edit_system
from auv_cosim.ssp_format.reader import SspError, read_ssp
from auv_cosim.study.run_metrics import AUV_TRANSIENT, depth_settling, plane_metrics

CURRENTS = ("slow", "fast1", "fast2")
UNCERTAINTIES = {"nominal": (0.0, 0), "plus20": (0.2, 0), "minus20": (-0.2, 0), "random20-seed1": (0.2, 1),
                 "random20-seed2": (0.2, 2)}  # name: (plant.uncertainty p, plant.uncertainty_seed)
BASE = "auv-{current}-sta-fins"  # the native system a scenario replaces one controller of
FIN_LIMIT = 0.349  # rad: the -fins plant's fin_limit (20 deg)
FIN_RATE_LIMIT = 0.52  # rad/s: its fin_rate_limit
PLANE_SIGNALS = {"steering": ("plant.psi", "reference.psi_r"), "diving": ("plant.z", "reference.z_r")}


@dataclass(frozen=True)
class Scenario:
    name: str  # "<current>-<uncertainty form>"
    current: str
    uncertainty: float
    seed: int


SCENARIOS = tuple(Scenario(f"{current}-{form}", current, p, seed)
                  for current in CURRENTS for form, (p, seed) in UNCERTAINTIES.items())


@dataclass(frozen=True)
class Criterion:
    name: str
    text: str  # what it measures, with its unit
    limits: dict  # plane -> the default limit (value <= limit passes)


CRITERIA = (
    Criterion("tracking_rms", "RMS tracking error after the transient [rad or m]",
              {"steering": 0.0175, "diving": 0.1}),
    Criterion("u_max", "max |u| commanded [rad]", {"steering": FIN_LIMIT, "diving": FIN_LIMIT}),
    Criterion("time_on_stop", "share of time with |u| at or beyond the fin limit [1]", {"steering": 0.2, "diving": 0.2}),
    Criterion("u_variation", "total variation of u per second [rad/s]",
              {"steering": 2 * FIN_RATE_LIMIT, "diving": 2 * FIN_RATE_LIMIT}),
    Criterion("settling", "longest depth settling time beyond the reference's own [s]", {"diving": 5.0}),
    Criterion("finite", "every recorded output finite [1 = yes]", {"steering": 1, "diving": 1}),
    Criterion("fmi", "the run ends without an FMI error [1 = yes]", {"steering": 1, "diving": 1}),
)
BOOLEAN_CRITERIA = ("finite", "fmi")  # passed when the value is 1 (the limit), not merely <= it


@dataclass
class Verdict:
    scenario: str
    criterion: str
    value: float  # measured (nan when not measured)
    limit: float
    passed: bool
    message: str
    waived: bool = False  # a failed self-check the user waived (--waive): reported, not counted


SELF_CHECKS = ("validate_fmu", "calling_sequence", "state_restore", "deterministic")  # what --waive takes


def limits_for(plane, overrides):
    """{criterion: limit} of a plane with the --limit NAME=VALUE overrides; SspError naming a wrong one."""
    limits = {c.name: c.limits[plane] for c in CRITERIA if plane in c.limits}
    for text in overrides:
        name, equals, value = text.partition("=")
        if not equals or name not in limits or name in BOOLEAN_CRITERIA:
            raise SspError(f"--limit {text!r}: not NAME=VALUE with NAME one of "
                           f"{', '.join(n for n in limits if n not in BOOLEAN_CRITERIA)}")
        try:
            limits[name] = float(value)
        except ValueError:
            raise SspError(f"--limit {text!r}: {value!r} is not a number") from None
        if not math.isfinite(limits[name]):
            raise SspError(f"--limit {text!r}: {value!r} is not a finite number")
    return limits


def chosen_scenarios(patterns):
    """The scenarios matching any of patterns (names or fnmatch patterns; none: all); SspError for a pattern
    that matches none."""
    if not patterns:
        return list(SCENARIOS)
    chosen = []
    for pattern in (p.strip() for text in patterns for p in text.split(",") if p.strip()):
        matched = [s for s in SCENARIOS if fnmatch.fnmatchcase(s.name, pattern)]
        if not matched:
            raise SspError(f"--scenarios {pattern!r} matches no scenario (scenarios: "
                           f"{', '.join(s.name for s in SCENARIOS)})")
        chosen += [s for s in matched if s not in chosen]
    return chosen


def measure(plane, command, system, h, stop_time, table):
    """{criterion: value} of one run's table; command: the column of the controller's u."""
    view = {name: table[name] for name in table.dtype.names}
    view[f"{plane}.u"] = table[command]
    finite = all(np.all(np.isfinite(table[name])) for name in table.dtype.names)
    values = {"finite": 1.0 if finite else 0.0, "fmi": 1.0,
              "digest": hashlib.sha256(table.tobytes()).hexdigest()}
    if not finite:
        return values
    row = plane_metrics(view, plane, system, h, stop_time)
    t = table["time"]
    after = t >= min(AUV_TRANSIENT, 0.5 * t[-1])
    u = table[command][after]
    values.update(tracking_rms=row["tracking_rms"], u_max=float(np.max(np.abs(table[command]))),
                  time_on_stop=float(np.mean(np.abs(u) >= FIN_LIMIT * (1 - 1e-9))),
                  u_variation=row["u_variation_per_s"])
    if plane == "diving":
        settling = depth_settling(view, system, stop_time)
        judged = not math.isnan(settling["settling_reference"])  # a depth step the reference settles after
        values["settling"] = settling["settling_max"] - settling["settling_reference"] if judged else None
    return values


def judge(scenario, values, limits, error=None):
    """[Verdict] of one scenario's measured values (or its run's error)."""
    verdicts = []
    for name, limit in limits.items():
        if error is not None:
            value = 0.0 if name == "fmi" else math.nan
            message = error if name == "fmi" else "not measured: the run failed"
            verdicts.append(Verdict(scenario, name, value, limit, False, message))
            continue
        value = values.get(name, math.nan)
        if value is None:
            verdicts.append(Verdict(scenario, name, math.nan, limit, True, f"{name} not judged: no depth step "
                                    "within the run after which the reference itself settles"))
            continue
        passed = value == limit if name in BOOLEAN_CRITERIA else bool(value <= limit)  # NaN fails
        relation = "<=" if passed else ">"
        message = (f"{name} = {value:.6g}, limit {limit:.6g}" if name not in BOOLEAN_CRITERIA
                   else f"{name}: {'yes' if passed else 'no'}")
        if name not in BOOLEAN_CRITERIA:
            message = f"{name} = {value:.6g} {relation} {limit:.6g}" if not math.isnan(value) else \
                f"{name} not measured (never settled, or NaN), limit {limit:.6g}"
        verdicts.append(Verdict(scenario, name, value, limit, passed, message))
    return verdicts


@dataclass
class CheckResult:
    verdicts: list  # [Verdict] per scenario and criterion, then the self-checks (scenario "fmu")
    against: list  # [Verdict] of the shipped controller (--against), or []
    worst: object  # (scenario, archive) of the run with the largest tracking_rms / limit, or None

    @property
    def passed(self):
        return all(v.passed or v.waived for v in self.verdicts)


def _edited_archives(fmu, plane, scenarios, fmus_dir, folder, maps, sets):
    """{current: edited .ssp} with the user's FMU as the plane's controller; EditError lists every problem."""
    edits = Edits(replace={plane: fmu}, map={f"{plane}.{k}": v for k, v in maps},
                  set={f"{plane}.{k}": v for k, v in sets})
    archives = {}
    for current in dict.fromkeys(s.current for s in scenarios):
        base = Path(fmus_dir) / f"{BASE.format(current=current)}.ssp"
        if not base.is_file():
            raise SspError(f"no {base} (run 'auv-cosim build')")
        archives[current] = edit_system(base, edits, Path(folder) / f"{base.stem}-{Path(fmu).stem}.ssp").path
    return archives


def _runs(engine, archives, plane, command, scenarios, stop_time, repeat_first):
    """{key: Outcome} of the scenarios' runs on the engine (and the first again, keyed ("repeat", name))."""
    from auv_cosim.study.sweep.worker import Job

    work, structures = [], {}  # each archive read once (its FMUs' model descriptions parsed once), not per scenario
    for k, scenario in enumerate(scenarios):
        archive = archives[scenario.current]
        if archive not in structures:
            structures[archive] = read_ssp(archive)
        structure = structures[archive]
        stop = structure.stop_time if stop_time is None else stop_time
        reduce = functools.partial(measure, plane, command, BASE.format(current=scenario.current),
                                   structure.step_size, stop)
        parameters = (("plant", "uncertainty", scenario.uncertainty), ("plant", "uncertainty_seed", scenario.seed))
        plugin = engine.load(archive)
        work.append((plugin, Job(scenario.name, parameters, stop_time, reduce=reduce)))
        if k == 0 and repeat_first:
            work.append((plugin, Job(("repeat", scenario.name), parameters, stop_time, reduce=reduce)))
    return {outcome.key: outcome for outcome in engine.run(work, progress=False)}


PROBED = ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2DoStep",
          "fmi2Terminate")  # the calls that move an instance between states, probed where the table forbids them
PROBE_STATES = ("instantiated", "initializationMode", "stepComplete", "terminated")
PROBE_STEP = 1e-3  # s: the communication step of the probes (the systems' step)


class _Probe:
    """One instance of the user's FMU in fmpy, brought into a state of the FMI 2.0 calling sequence."""

    def __init__(self, unzipped, md):
        from fmpy.fmi2 import FMU2Slave

        from auv_cosim.master.slaves import Log

        self.log = Log()  # the FMU's messages kept, not printed (a refused call logs why)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="probe")
        self.fmu.instantiate(callbacks=self.log.callbacks)
        self.inputs = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.calls = {"fmi2SetupExperiment": lambda: self.fmu.setupExperiment(startTime=0.0),
                      "fmi2EnterInitializationMode": self.fmu.enterInitializationMode,
                      "fmi2ExitInitializationMode": self.fmu.exitInitializationMode,
                      "fmi2DoStep": lambda: self.fmu.doStep(0.0, PROBE_STEP), "fmi2Terminate": self.fmu.terminate}

    def reach(self, state):
        """Legal calls from instantiated to state."""
        path = {"instantiated": (), "initializationMode": ("fmi2SetupExperiment", "fmi2EnterInitializationMode"),
                "stepComplete": ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode"),
                "terminated": ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                               "fmi2Terminate")}[state]
        for call in path:
            self.calls[call]()

    def refuses(self, call):
        """True when call returns fmi2Error or worse (fmpy raises for it)."""
        try:
            self.calls[call]()
        except Exception:
            return True
        return False

    def steps(self, first, count):
        """The outputs after each of count steps from step first, the inputs a known function of the step."""
        rows = []
        for n in range(first, first + count):
            if self.inputs:
                self.fmu.setReal(self.inputs, [0.01 * math.sin(0.1 * n + k) for k in range(len(self.inputs))])
            self.fmu.doStep(n * PROBE_STEP, PROBE_STEP)
            rows.append(tuple(self.fmu.getReal(self.outputs)))
        return rows

    def free(self):
        try:
            self.fmu.fmi2FreeInstance(self.fmu.component)  # no dlclose (see auv_cosim.master.slaves)
        except Exception:
            pass


def _calling_sequence(unzipped, md):
    """The calls of PROBED the FMU accepts in a state where FMI 2.0 forbids them (a fresh instance each)."""
    from auv_cosim.fmi.calling_sequence import ALLOWED

    accepted, probed = [], 0
    for state in PROBE_STATES:
        for call in PROBED:
            if state in ALLOWED[call]:
                continue
            probe = _Probe(unzipped, md)
            probed += 1
            try:
                probe.reach(state)
                if not probe.refuses(call):
                    accepted.append(f"{call} in {state}")
            finally:
                probe.free()
    return accepted, probed


def _state_restored(unzipped, md):
    """True when 50 steps after a saved and restored FMU state repeat the 50 steps after it was saved."""
    probe = _Probe(unzipped, md)
    try:
        probe.reach("stepComplete")
        probe.steps(0, 100)
        state = probe.fmu.getFMUstate()
        first = probe.steps(100, 50)
        probe.fmu.setFMUstate(state)
        again = probe.steps(100, 50)
        probe.fmu.freeFMUstate(state)
        return first == again
    finally:
        probe.free()


def _probes(fmu):
    """Verdicts of the FMU's calling sequence and, where it says it can, of its saved and restored state."""
    from fmpy import extract, read_model_description

    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu))
    verdicts = []
    try:
        accepted, probed = _calling_sequence(unzipped, md)
        verdicts.append(Verdict("fmu", "calling_sequence", float(len(accepted)), 0.0, not accepted,
                                "FMI 2.0 calling sequence (section 4.2.4): " + (
                                    f"accepted where it must return fmi2Error: {', '.join(accepted)}" if accepted
                                    else f"all {probed} forbidden state changes refused")))
        if md.coSimulation.canGetAndSetFMUstate:
            try:
                same = _state_restored(unzipped, md)
                message = "steps after a restored state " + ("repeat" if same else "differ from") + " those after saving it"
            except Exception as error:
                same, message = False, f"saving or restoring the state failed: {error}"
            verdicts.append(Verdict("fmu", "state_restore", 1.0 if same else 0.0, 1.0, same, message))
    finally:
        import shutil

        shutil.rmtree(unzipped, ignore_errors=True)
    return verdicts


def _validation(fmu):
    """The verdict of fmpy's validate_fmu (pure Python, about 1-2 s for its structured-name grammar: run_check runs it
    in a thread while the Dask workers run the scenarios)."""
    from fmpy.validation import validate_fmu

    try:
        problems = validate_fmu(str(fmu))
    except Exception as error:  # fmpy raises for a model description its schema refuses
        problems = [" ".join(str(error).split())]
    return Verdict("fmu", "validate_fmu", float(len(problems)), 0.0, not problems,
                   "fmpy validate_fmu: " + ("; ".join(problems) if problems else "no problem"))


def _self_checks(fmu, validation, outcomes, scenarios):
    verdicts = [validation]
    verdicts += _probes(fmu)
    first, again = outcomes.get(scenarios[0].name), outcomes.get(("repeat", scenarios[0].name))
    if first is not None and again is not None and first.status == again.status == "ok":
        same = first.result["digest"] == again.result["digest"]
        verdicts.append(Verdict("fmu", "deterministic", 1.0 if same else 0.0, 1.0, same,
                                f"{scenarios[0].name} run twice: " + ("the same table, bit for bit" if same
                                                                      else "the tables differ")))
    return verdicts


def _refuse_fmi3(fmu):
    """The self-checks are FMI 2.0's (its calling sequence, fmpy's FMU2Slave): an FMI 3.0 FMU is refused by name;
    a file that is no readable FMU is left to the edits' checks, which name what is wrong with it."""
    from auv_cosim.ssp_format import fmi_versions
    from auv_cosim.ssp_format.edits import _user_model_description

    try:
        md = _user_model_description(Path(fmu), "check")
    except SspError:
        return
    if fmi_versions.is_fmi3(md):
        raise SspError(f"{Path(fmu).name} is an FMI {md.fmiVersion} FMU: check's own FMI checks are FMI 2.0's, so it "
                       "judges FMI 2.0 FMUs only (auv-cosim run --replace runs an FMI 3.0 controller)")


def run_check(fmu, plane, scenarios=(), stop_time=None, maps=(), sets=(), limits=(), fmus_dir="fmus/native",
              workers=None, against=None, waive=(), worst_table=True, engine=None):
    """The CheckResult of the user's controller FMU on plane; SspError for bad input (before any run).
    waive: self-checks (SELF_CHECKS) whose failure is reported but does not fail the check. worst_table: run the
    worst scenario again for its table (the summary's plot; False leaves CheckResult.worst's table None). engine:
    a started auv_cosim.study.sweep.engine.Engine to run on (several checks sharing its workers), else one of
    workers is started and stopped here."""

    unknown = [name for name in waive if name not in SELF_CHECKS]
    if unknown:
        raise SspError(f"--waive {', '.join(unknown)}: not a self-check (self-checks: {', '.join(SELF_CHECKS)})")

    if plane not in PLANE_SIGNALS:
        raise SspError(f"--plane {plane!r} is not steering or diving")
    if stop_time is not None and not (math.isfinite(stop_time) and stop_time > 0):
        raise SspError(f"--stop-time {stop_time!r} must be a positive number of seconds")
    _refuse_fmi3(fmu)
    limit_values = limits_for(plane, limits)
    chosen = chosen_scenarios(scenarios)
    command = f"{plane}.{dict(maps).get('u', 'u')}"
    with tempfile.TemporaryDirectory(prefix="auvcosim_check_") as folder:
        archives = _edited_archives(fmu, plane, chosen, fmus_dir, folder, maps, sets)
        shipped = _shipped(fmus_dir, archives, against) if against else None
        with _engine(engine, workers) as running, ThreadPoolExecutor(max_workers=1) as thread:
            validation = thread.submit(_validation, fmu)  # while the workers run, this process would only wait
            outcomes = _runs(running, archives, plane, command, chosen, stop_time, repeat_first=True)
            theirs = _runs(running, shipped, plane, f"{plane}.u", chosen, stop_time, False) if against else {}
            validation = validation.result()
        verdicts, worst, worst_ratio = [], None, -1.0
        for scenario in chosen:
            outcome = outcomes[scenario.name]
            error = None if outcome.status == "ok" else outcome.error
            verdicts += judge(scenario.name, outcome.result, limit_values, error)
            ratio = math.inf if error else outcome.result.get("tracking_rms", math.inf) / limit_values["tracking_rms"]
            if not ratio <= worst_ratio:
                worst, worst_ratio = scenario, ratio
        for verdict in _self_checks(fmu, validation, outcomes, chosen):
            verdict.waived = not verdict.passed and verdict.criterion in waive
            verdicts.append(verdict)
        theirs_verdicts = []
        for scenario in chosen if against else ():
            outcome = theirs[scenario.name]
            theirs_verdicts += judge(scenario.name, outcome.result, limit_values,
                                     None if outcome.status == "ok" else outcome.error)
        table = _worst_table(archives[worst.current], worst, stop_time) if worst and worst_table else None
    return CheckResult(verdicts, theirs_verdicts, (worst, table))


def _engine(engine, workers):
    """A context giving the engine to run on: the caller's (left running), or a new one of workers."""
    import contextlib

    from auv_cosim.study.sweep.engine import Engine

    return contextlib.nullcontext(engine) if engine is not None else Engine(workers=workers)


SHIPPED = {"StaSmc": "sta", "SignDoSmc": "signdo", "UdeSmc": "ude", "LqiController": "lqi"}  # FMU: its systems' name


def shipped_design(fmus_dir, fmu, plane, current="fast2"):
    """[(VARIABLE, VALUE)] for --set: the -fins design of the shipped controller fmu (a key of SHIPPED) on plane, its
    parameters as the shipped auv-<current>-<controller>-fins system binds them (check's base system binds the
    STA-SMC's, whose names the other controllers partly share)."""
    archive = Path(fmus_dir) / f"auv-{current}-{SHIPPED[fmu]}-fins.ssp"
    if not archive.is_file():
        raise SspError(f"no {archive} (run 'auv-cosim build')")
    return [(p.name, _text(p.value)) for p in read_ssp(archive).component(plane).parameters]


def _text(value):
    """A bound value as --set reads it (a Real to its last digit)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def _shipped(fmus_dir, archives, against):
    """{current: the shipped -fins system of controller against}; SspError when one is not built."""
    shipped = {c: Path(fmus_dir) / f"auv-{c}-{against}-fins.ssp" for c in archives}
    missing = [str(p) for p in shipped.values() if not p.is_file()]
    if missing:
        raise SspError(f"--against {against!r}: no {', '.join(missing)} (shipped controllers: signdo, ude, sta, lqi)")
    return shipped


def _worst_table(archive, scenario, stop_time):
    """The table of the worst run, run again in this process (its rows up to an error, if it failed)."""
    from auv_cosim.master import simulate

    try:
        return simulate(archive, stop_time=stop_time, edits=Edits(set={"plant.uncertainty": scenario.uncertainty,
                                                                        "plant.uncertainty_seed": scenario.seed}))
    except Exception as error:  # a failing run: its rows before the failure, if any
        return getattr(error, "partial", None)


def junit_xml(result, path):
    """One testcase per scenario x criterion (and per self-check), the measured value and limit in the message."""
    suite = ET.Element("testsuite", name="auv-cosim check", tests=str(len(result.verdicts)),
                       failures=str(sum(not (v.passed or v.waived) for v in result.verdicts)),
                       skipped=str(sum(v.waived for v in result.verdicts)))
    for v in result.verdicts:
        case = ET.SubElement(suite, "testcase", classname=f"check.{v.scenario}", name=v.criterion)
        if v.waived:
            ET.SubElement(case, "skipped", message=f"waived: {v.message}")
        elif not v.passed:
            ET.SubElement(case, "failure", message=v.message).text = v.message
        else:
            ET.SubElement(case, "system-out").text = v.message
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(suite).write(path, encoding="utf-8", xml_declaration=True)
    return Path(path)


def _cell(verdict):
    if verdict.criterion in BOOLEAN_CRITERIA:
        return "pass" if verdict.passed else "**FAIL**"
    value = "-" if math.isnan(verdict.value) else f"{verdict.value:.4g}"
    return value if verdict.passed else f"**{value}**"


SUMMARY_FILES = ("summary.md", "worst.png")  # what --out holds (summary())


def summary(result, fmu, plane, out, against=None):
    """out/summary.md: the table (scenario x criterion, failures in bold), the self-checks, the plot of the worst
    run (out/worst.png); returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [v for v in result.verdicts if v.scenario != "fmu"]
    names = list(dict.fromkeys(v.criterion for v in rows))
    theirs = {(v.scenario, v.criterion): v for v in result.against}
    lines = [f"# auv-cosim check: {Path(fmu).name} on the {plane} plane", "",
             f"{'All criteria pass.' if result.passed else 'Some criteria FAIL (in bold).'}", "",
             "| scenario | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    limits = {v.criterion: v.limit for v in rows}
    lines.append("| limit | " + " | ".join(f"{limits[n]:.4g}" for n in names) + " |")
    for scenario in dict.fromkeys(v.scenario for v in rows):
        cells = {v.criterion: v for v in rows if v.scenario == scenario}
        lines.append(f"| {scenario} | " + " | ".join(_cell(cells[n]) for n in names) + " |")
        if theirs:
            lines.append(f"| {scenario} ({against}) | " + " | ".join(_cell(theirs[(scenario, n)]) for n in names)
                         + " |")
    lines += ["", "FMU self-checks:", ""]
    lines += [f"- {v.criterion}: {'pass' if v.passed else 'waived' if v.waived else 'FAIL'} ({v.message})"
              for v in result.verdicts if v.scenario == "fmu"]
    failed = [v for v in rows if not v.passed]
    if failed:
        lines += ["", "Failures:", ""] + [f"- {v.scenario}: {v.message}" for v in failed]
    written = []
    scenario, table = result.worst
    if table is not None and len(table):
        picture = _plot(table, plane, scenario, out / "worst.png")
        lines += ["", f"The worst run ({scenario.name}, the largest tracking RMS against its limit):", "",
                  f"![worst run]({picture.name})"]
        written.append(picture)
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [out / "summary.md"] + written


def _plot(table, plane, scenario, path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    signal, reference = PLANE_SIGNALS[plane]
    commands = [n for n in table.dtype.names if n.startswith(f"{plane}.")]
    figure, (top, bottom) = pyplot.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(table["time"], table[signal], label=signal)
    top.plot(table["time"], table[reference], "k--", label=reference)
    top.legend()
    for name in commands:
        bottom.plot(table["time"], table[name], label=name)
    for sign in (1, -1):
        bottom.axhline(sign * FIN_LIMIT, color="r", linewidth=0.8)
    bottom.set_xlabel("time [s]")
    bottom.legend()
    top.set_title(f"{plane}, {scenario.name}")
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    pyplot.close(figure)
    return path


def check_cli(args):
    """`auv-cosim check`: prints one line per failing verdict and the counts; returns the exit code (0 or 1)."""
    import sys

    fmu = Path(args.fmu)
    if args.out:  # before the runs: no link out of the folder, no file of the summary's names that it did not write
        check_out_folder(args.out)
        refuse_foreign(args.out, SUMMARY_FILES)
    maps = [_pair(t, "--map", "CONNECTOR=VARIABLE") for t in args.map]
    sets = [_pair(t, "--set", "VARIABLE=VALUE") for t in args.set]
    result = run_check(fmu, args.plane, args.scenarios, args.stop_time, maps, sets, args.limit, args.fmus,
                       args.workers, args.against, args.waive, worst_table=args.out is not None)
    if args.junit:
        print(junit_xml(result, args.junit))
    if args.out:
        written = summary(result, fmu, args.plane, args.out, args.against)
        record_written(args.out, written)
        for path in written:
            print(path)
    for verdict in result.verdicts:
        if not verdict.passed:
            print(f"{'WAIVED' if verdict.waived else 'FAIL'} {verdict.scenario} {verdict.criterion}: {verdict.message}",
                  file=sys.stderr)
    failed = sum(not (v.passed or v.waived) for v in result.verdicts)
    print(f"check {fmu.name} ({args.plane}): {len(result.verdicts) - failed} of {len(result.verdicts)} verdicts pass")
    return 1 if failed else 0


def _pair(text, option, form):
    key, equals, value = text.partition("=")
    if not (equals and key and value) or "." in key:
        raise SspError(f"{option} {text!r} is not {form} (the FMU's own names, no component prefix)")
    return key, value
