"""The verdict's simulation: the design run once on the worst-case plant, with the fin's stop, rate limit and lag.

The fin budget of auv_cosim.design.rule is linear: it is blind to the fin's rate limit and lag and to the
limit cycles they make (issue 20: a 45 deg phase-margin design passes the budget, then sits on the stop;
issue 24: with a 0.1 rad/s fin the budget said "fits" and the depth error was 0.83 m RMS). So the verdict
also simulates each designed controller (signDO, UDE, STA, LQI, with the gains of the parameter set as
written: rounded, FMU defaults for what the set leaves out) on one plane, with the same plain-Python models
the FMUs run:

- the plant: the named plane of the AuvPlant (auv_cosim.plant_fmu.auv_plant.model.auv_planes) at the
  design's u0, every hydrodynamic coefficient scaled by 1 + p' at the p' of the budget's worst plant (the one
  that needs the most fin: Budget.worst, an end of the +-p uncertainty the design budgets for), with the fin
  actuator of the specification (auv_cosim.plant_fmu.common.fin_actuator: lag fin_lag -> rate limit fin_rate
  -> stops at +-fin_limit), starting at rest;
- the current the specification names: its paper profile times current_scale, d = bias + amplitude
  sin(omega t + phase) (auv_cosim.plant_fmu.ocean_current.model.Sinusoid); for bounds given as |d|max and
  |d'|max, the sinusoid that reaches both, |d|max sin((|d'|max / |d|max) t) (the constant |d|max when
  |d'|max = 0); none without a current;
- the manoeuvre: the Reference FMU's model with the parameters the set binds (the plane's signal
  'steps_limited' within the specification's limits, the Reference's other defaults: the heading's 0.5 rad
  switch at 0 s, the depth's -2 m switch at 10 s), for SIMULATION_TIME = 50 s: the switch, its transition
  (about 20 s at the default limits) and the hold after it;
- the loop as the master steps the AUV systems (Gauss-Seidel in their element order, step STEP = 1e-3 s of
  auv_cosim.vehicle.experiments.AUV_EXPERIMENT): the plant over [t_n, t_n+1] under the command and the
  current of t_n, then the controller samples the plant and the reference at t_n+1.

Measured after the start-up transient, t >= SETTLED_AFTER = 10 s (the report's ACCEPTANCE_AFTER,
auv_cosim.study.report.fins), over the steps that start there:
- stop_share: the share of the time on the stop, the AuvPlant's delta_*_saturated flag (the command held
  over the step at or beyond the stop: the clamp acts, or the actuator drives the fin into its stop);
- rate_share: the share of the time on the rate limit (at the start of the step |command - angle| exceeds
  fin_rate fin_lag, so the fin moves at its rate limit), reported, not judged: a sliding-mode command
  switches every step, so signDO is on it most of the time by design;
- tracking_rms: the RMS of x3 - x3_r (heading [rad] or depth [m]) at the ends of those steps.

A controller does not fit (one problem line each, with its numbers) if its stop_share exceeds STOP_SHARE_LIMIT
(one half: the fin on its stop most of the time has no authority left for feedback in one direction; the
limit cycles of issue 20 sit there 79-95 % of the time) or its tracking_rms exceeds TRACKING_BOUNDS (1 deg of
heading, 0.1 m of depth: the acceptance targets of the -fins systems, auv_cosim.study.report.fins.TARGETS), or
if its state leaves the floating-point range. A plane given by (A, b) has no Reference model: it is not
simulated, and its verdict says so. Cost: about 0.3 s of CPU per controller (plain Python, 50,000 steps).
The numbers come from plain float arithmetic and the C library's exp, sin and sqrt on the gains as the set
writes them (rounded), not from LAPACK, so they do not depend on the machine's linear-algebra kernels.
"""
import functools
import math
from dataclasses import dataclass, replace

from auv_cosim import registry
from auv_cosim.design.parameter_set import DESIGN_GROUPS, REFERENCE_GROUP, parameter_groups
from auv_cosim.design.rule import SIGNALS, plane_design
from auv_cosim.plant_fmu.auv_plant.model import auv_planes
from auv_cosim.plant_fmu.ocean_current.model import Sinusoid
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT

SIMULATION_TIME = 50.0  # s: the manoeuvre (module docstring)
STEP = AUV_EXPERIMENT.step  # s: the AUV systems' communication step
SETTLED_AFTER = 10.0  # s: the start-up transient left out of every measure
STOP_SHARE_LIMIT = 0.5  # of the time after SETTLED_AFTER: more on the stop does not fit
TRACKING_BOUNDS = {"steering": math.radians(1.0), "diving": 0.1}  # rad, m: RMS after SETTLED_AFTER
TRACKED = {"steering": ("heading", "rad"), "diving": ("depth", "m")}  # the plane's tracked signal and its unit
KEPT_REFERENCES = 4  # reference trajectories kept (reference_trajectory), 0 to inf
TITLES = {"signdo": "signDO", "ude": "UDE", "sta": "STA", "lqi": "LQI"}  # of the design groups


@dataclass(frozen=True)
class Run:
    """One controller simulated on the worst-case plant (module docstring for the measures)."""

    controller: str  # its design group (auv_cosim.design.parameter_set.DESIGN_GROUPS)
    stop_share: float  # [0, 1]
    rate_share: float  # [0, 1]
    tracking_rms: float  # rad or m (inf when the state left the floating-point range)


@dataclass(frozen=True)
class Simulation:
    """Every designed controller simulated once on the worst-case plant p' [1], and what does not fit."""

    plant: float  # p' of the plant simulated
    runs: tuple  # Run, in DESIGN_GROUPS order
    problems: tuple  # one line per controller that does not fit


def current(spec):
    """The Sinusoid of the specification's current (module docstring)."""
    if spec.disturbance_shape is not None:
        return Sinusoid(*spec.disturbance_shape)
    if spec.disturbance == 0.0 or spec.disturbance_rate == 0.0:
        return Sinusoid(spec.disturbance, 0.0, 0.0, 0.0)  # none, or the constant |d|max
    return Sinusoid(0.0, spec.disturbance, spec.disturbance_rate / spec.disturbance, 0.0)


def reference_trajectory(design, steps):
    """(x_r + dx_r of the plane at t_n = n STEP for n = 0..steps), from the Reference model the set binds (its step
    from t_(n-1) gives the outputs at t_(n-1) + STEP: that time, to the bit). The designs of a plane for every
    current bind the same reference: the last KEPT_REFERENCES are kept (12 MB each)."""
    spec = design.spec
    parameters = dict(parameter_groups(design)[REFERENCE_GROUP], u0=spec.u0)
    return _kept_trajectory(tuple(sorted(parameters.items())), spec.plane, steps)


@functools.lru_cache(maxsize=KEPT_REFERENCES)
def _kept_trajectory(parameters, plane, steps):
    model = registry.fmu("Reference").build(dict(parameters))
    return (model.plane_at(plane, 0.0),) + tuple(model.plane_at(plane, n * STEP + STEP) for n in range(steps))


def worst_plane(design):
    """The AuvPlane of the design's plane at the budget's worst p', with the specification's fin actuator."""
    spec = design.spec
    steering, diving = auv_planes(u0=spec.u0, uncertainty=design.budget.worst, fin_limit=spec.fin_limit,
                                  fin_dynamics=(spec.fin_rate, spec.fin_lag))
    return steering if spec.plane == "steering" else diving


def run(design, group, references, disturbances):
    """The Run of one designed controller (module docstring) over the precomputed reference and current."""
    controller = registry.fmu(DESIGN_GROUPS[group][0]).build(dict(parameter_groups(design)[group]))
    plane = worst_plane(design)
    plant, fin = plane.plant, plane.actuator
    plane.start(0.0, disturbances[0])
    command = controller.start(0.0, (plant.x1, plant.x2, plant.x3) + references[0])[0]
    first = math.ceil(SETTLED_AFTER / STEP - 1e-9)  # the first step that starts at t >= SETTLED_AFTER
    on_stop = on_rate = 0
    squares = 0.0
    for n in range(len(references) - 1):
        if n >= first and abs(command - fin.angle) > fin.ramp_band:
            on_rate += 1
        plane.step(command, disturbances[n], STEP)
        if n >= first:
            on_stop += plane.saturated == 1.0
            error = plant.x3 - references[n + 1][2]
            squares += error * error
        command = controller.step(n * STEP, STEP, (plant.x1, plant.x2, plant.x3) + references[n + 1])[0]
        if not math.isfinite(command + plant.x3):
            return Run(group, math.nan, math.nan, math.inf)
    measured = len(references) - 1 - first
    return Run(group, on_stop / measured, on_rate / measured, math.sqrt(squares / measured))


def _problem(design, result):
    """The line of a Run that does not fit, or None."""
    spec = design.spec
    signal, unit = TRACKED[spec.plane]
    bound = TRACKING_BOUNDS[spec.plane]
    if not math.isfinite(result.tracking_rms):
        return (f"simulated on the worst-case plant (p' = {design.budget.worst:+.3g}), {TITLES[result.controller]} "
                "leaves the floating-point range")
    if result.stop_share <= STOP_SHARE_LIMIT and result.tracking_rms <= bound:
        return None
    return (f"simulated on the worst-case plant (p' = {design.budget.worst:+.3g}) with the fin's stop, rate limit and "
            f"lag, {TITLES[result.controller]} sits on the stop {result.stop_share:.1%} of the time after "
            f"{SETTLED_AFTER:g} s (at most {STOP_SHARE_LIMIT:.0%}), on the rate limit {result.rate_share:.1%}, and "
            f"tracks the {signal} with {result.tracking_rms:.3g} {unit} RMS (at most {bound:.3g} {unit})")


def simulate(design, groups=tuple(DESIGN_GROUPS)):
    """The Simulation of a PlaneDesign of a named plane (module docstring), of the controllers of the design groups
    given (default: every one); None for a plane given by (A, b)."""
    if design.spec.plane not in SIGNALS:
        return None
    steps = round(SIMULATION_TIME / STEP)
    try:
        references = reference_trajectory(design, steps)
    except ValueError as error:  # the Reference FMU refuses the limits the set binds (a transition too long...)
        return Simulation(design.budget.worst, (), (f"not simulated: the Reference FMU refuses the reference the "
                                                    f"parameter set binds: {error}",))
    wave = current(design.spec)
    disturbances = [wave.value(n * STEP) for n in range(steps + 1)]
    runs = tuple(run(design, group, references, disturbances) for group in groups)
    return Simulation(design.budget.worst, runs,
                      tuple(line for line in (_problem(design, r) for r in runs) if line is not None))


def with_simulation(design):
    """The PlaneDesign with its Simulation (None for a plane given by (A, b)) and the simulation's problems added
    to the verdict's."""
    simulation = simulate(design)
    if simulation is None:
        return replace(design, simulation=None)
    return replace(design, simulation=simulation, problems=design.problems + simulation.problems)


def simulated_design(**specification):
    """with_simulation(plane_design(**specification)): the design `auv-cosim design` prints and writes."""
    return with_simulation(plane_design(**specification))
