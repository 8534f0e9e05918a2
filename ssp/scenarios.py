"""Every co-simulated system, in one table: the single source of truth of their numbers.

A system is named ``<plant>-<current>-<controller>``. The paper's numbers come from
auv_cosim.vehicle.paper_gains, auv_cosim.vehicle.nps_auv2, .third_order, .auv and .current; the
.ssd files under ssp/systems/ and in the .ssp archives are generated from this table
by auv_cosim.ssp.writer (and a test checks the committed ones against it).

- ``benchmark-<slow|fast>-<signdo|ude|sta>``: the third-order plant of eq. (32)
  under the disturbances of section 3.2.4, one controller on the benchmark's
  A, B and surface S; 40 s at h = 1e-4.
- ``auv-<slow|fast1|fast2>-<signdo|ude|sta>``: the NPS AUV II planes with 20 %
  hydrodynamic uncertainty under the currents (49)-(51) on both planes, one
  controller per plane (steering: A_y, b_y, S_y; diving: A_z, b_z, S_z), the
  reference FMU's default trajectories; 100 s at h = 1e-3.
- mixed systems, derived by :func:`swap_controller`, e.g. ``auv-fast2-mixed``.
- beside the paper, ``auv-<slow|fast1|fast2>-<signdo|ude|sta|lqi>-fins``: the same planes on a vehicle with
  real fins (the AuvPlant's fin actuator: +-0.349 rad, 0.52 rad/s, 0.1 s lag), the currents scaled to a
  0.175 rad peak, every controller designed by auv_cosim.design.rule (designs read from ssp/designs/,
  written by ``python -m auv_cosim.ssp.fin_designs``), commands limited to the fins.
- beside the paper, ``npsauv-<beam|gm|fast1>-<signdo|ude|sta|lqi|mixed>``: the -fins controllers (same designs)
  on the nonlinear 6-DOF NpsAuv with real fins, in physical currents (m/s) that move the water; 100 s at h = 1e-3.
- beside the paper, ``auv-<slow|fast1|fast2>-<signdo|ude|sta|lqi>-sensors`` and ``npsauv-beam-<...>-sensors``: each
  -fins (npsauv-beam) system with one AuvSensors between the plant and the controllers (noisy states sampled at
  20 Hz), the controllers stepped at 20 Hz (their own communication step) with designs for what they measure
  (ssp/designs/sensors-*: the 20 Hz, the sensors' latency and noise, the integral surface; written by the same
  ``python -m auv_cosim.ssp.fin_designs``).

Component order is the Gauss-Seidel order a master uses by default: plant,
current, reference, then the controllers (the ideal sampled loop u_k = f(x_k, r_k)).

Why one file of about 870 lines: the scenarios are one table, the single place every number of every
system comes from; its blocks (the paper's systems, -fins, npsauv, -sensors) share the Component, System and
controller entries defined here.
"""
import functools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path

from lxml import etree

from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.vehicle import nps_auv2
from auv_cosim.plant_fmu.third_order_plant import model as third_order
from auv_cosim.plant_fmu.ocean_current.model import PROFILES
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.vehicle.nps_auv2 import FIN_RATE_LIMIT, FIN_TIME_CONSTANT
from auv_cosim.ssp_format.archive import SAFE_XML
from auv_cosim.ssp_format.reader import parameter_values as read_parameter_values

# Section 6: "20 % uncertainty in hydrodynamic parameters", applied to the plant
# only (every coefficient scaled by 1 + p; the controllers keep the nominal model).
AUV_UNCERTAINTY = 0.2

# (start, stop, communication step) [s]. The benchmark's claims (every controller
# below 1e-3 under the slow disturbance, only STA under the fast one) need h = 1e-4:
# at h = 1e-3 STA ends at max|x| = 3.3e-3 instead of 6.1e-5 (ZOH-sampled controller).
BENCHMARK_EXPERIMENT = (0.0, 40.0, 1e-4)  # section 3.2.4, figs. 4-9
AUV_EXPERIMENT = (0.0, 100.0, 1e-3)  # section 6, figs. 11-16

def _observer_parameters(k1):
    """Observer parameters of each controller FMU; only signDO's K1 differs between the plants.

    The gain domains are the readings under which the paper's claims hold: K1 in
    input units; the STA gains act on sigma through (S B)^-1 (without it, STA under
    5 sin(1.2 t) ends at max|x| = 0.07 instead of 6e-5 on the benchmark).
    """
    return {
        "signdo": (("K1", k1), ("gain_domain", "input")),
        "ude": (("tau", paper.TAU), ("K2", paper.K2)),
        "sta": (("K3", paper.K3), ("K4", paper.K4), ("gain_domain", "sigma")),
    }


OBSERVER_PARAMETERS = {"benchmark": _observer_parameters(paper.K1_BENCHMARK), "auv": _observer_parameters(paper.K1)}


def nominal_plane(plane):
    """(A, b, the paper's surface S) of a plane: "benchmark" (eq. 32), "steering" or "diving" (eqs. 2-5)."""
    if plane == "benchmark":
        return third_order.A, third_order.B, paper.SURFACE_BENCHMARK
    if plane == "steering":
        return (*steering_matrices(), paper.SURFACE_Y)
    if plane == "diving":
        return (*diving_matrices(), paper.SURFACE_Z)
    raise ValueError(f"unknown plane {plane!r}: one of benchmark, steering, diving")


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the table: its FMU, its title, the parameters it binds on a plane, where it runs.

    parameters(family, plane) -> ((name, value), ...) in binding order; family is "benchmark" or "auv",
    plane one of nominal_plane's. families: the plant families that get a system with this controller.
    design: the design hook, opt-in: the group of the committed plane designs (ssp/designs/*.ssv, written by
    auv_cosim.ssp.fin_designs from auv_cosim.design.parameter_set.DESIGN_GROUPS) whose parameters the controller
    takes in the -fins and npsauv systems; None (the default) gives it no such systems.
    """

    fmu: str
    title: str
    parameters: object
    families: tuple = ("benchmark", "auv")
    design: str | None = None


def _smc_parameters(controller):
    """The paper's SMC binding: nominal model, surface and K, then the observer's parameters."""
    def parameters(family, plane):
        return plane_parameters(*nominal_plane(plane)) + OBSERVER_PARAMETERS[family][controller]
    return parameters


def _lqi_parameters(family, plane):
    """The LQI baseline's binding: the plane's nominal model and the gains auv_cosim.design.lqi designs for it
    (Bryson's rule, the same for every plane; design time, hence imported here)."""
    from auv_cosim.design.lqi import plane_gains

    a, b, _ = nominal_plane(plane)
    kx, ki = plane_gains(plane, a, b)
    values = [(f"A{i + 1}{j + 1}", a[i][j]) for i in range(3) for j in range(3)]
    values += [(f"B{i + 1}", b[i]) for i in range(3)] + [(f"Kx{i + 1}", k) for i, k in enumerate(kx)]
    return tuple(values) + (("Ki", ki),)


# The controllers of the table, one entry each; a system is made for every family an entry names.
CONTROLLERS = {
    "signdo": ControllerEntry("SignDoSmc", "signDO-SMC (21)", _smc_parameters("signdo"), design="signdo"),
    "ude": ControllerEntry("UdeSmc", "UDE-SMC (26)", _smc_parameters("ude"), design="ude"),
    "sta": ControllerEntry("StaSmc", "STA-SMC (31)", _smc_parameters("sta"), design="sta"),
    "lqi": ControllerEntry("LqiController", "LQI (linear baseline)", _lqi_parameters, ("auv",), design="lqi"),
}
CONTROLLER_FMUS = {key: entry.fmu for key, entry in CONTROLLERS.items()}
CONTROLLER_TITLES = {key: entry.title for key, entry in CONTROLLERS.items()}

# Current profile names of the OceanCurrent FMU (auv_cosim.plant_fmu.ocean_current.model.PROFILES), per system tag.
BENCHMARK_CURRENTS = {"slow": ("slow", "slow disturbance"), "fast": ("benchmark_fast", "fast disturbance")}
AUV_CURRENTS = {"slow": ("slow", "slow current (49)"),
                "fast1": ("fast1", "fast current (50)"),
                "fast2": ("fast2", "fast current (51)")}

STEERING_STATES = ("v", "r", "psi")
DIVING_STATES = ("q", "theta", "z")

# The plot of each plant family, as data: auv_cosim.ssp.writer stores it in every .ssp archive as
# resources/plot.json (the format is in its docstring) and auv_cosim.plotting draws it. A line is
# (column, legend, role): a "reference" is what the "signal"s of its panel should follow (a reference
# trajectory, or the true lumped uncertainty an observer estimates) and is drawn on top of them.
PLOT_FORMAT = 1  # version of the plot description format
SIGNAL, REFERENCE = "signal", "reference"


@dataclass(frozen=True)
class PlotPanel:
    """One panel: its title, the quantity and unit of its y axis, its lines (column, legend, role).

    fin_limit: mark +-the plant's fin limit (its fin_limit parameter, default nps_auv2.FIN_LIMIT [rad]) and draw
    the axis symlog, linear within the limit, so that a command of tens of rad and the limit both show.
    """

    title: str  # above the panel
    quantity: str  # the y axis reads "<quantity> [<unit>]"
    unit: str  # the physical unit of every line (a controller's "1" output takes its plane's: u in rad)
    lines: tuple  # ((column, legend, SIGNAL or REFERENCE), ...), at least one signal
    fin_limit: bool = False

    def description(self, system):
        """The panel as the JSON object of the plot description, with the lines whose column is an output of
        the system's FMUs (a controller without a sigma has no sigma line); None when no signal is left."""
        from auv_cosim import registry

        outputs = {f"{c.name}.{name}" for c in system.components
                   for name, (causality, _, _) in registry.fmu(c.fmu).interface().items() if causality == "output"}
        lines = [{"column": c, "legend": legend, "role": role} for c, legend, role in self.lines if c in outputs]
        if not any(line["role"] == SIGNAL for line in lines):
            return None
        panel = {"title": self.title, "quantity": self.quantity, "unit": self.unit, "lines": lines,
                 "marks": [], "scale": "linear"}
        if self.fin_limit:
            limit = dict(system.component("plant").parameters).get("fin_limit", nps_auv2.FIN_LIMIT)
            text = f"fin limit \u00b1{limit:g} rad (\u00b1{math.degrees(limit):.0f}\u00b0)"
            panel.update(marks=[{"value": limit, "label": text}, {"value": -limit, "label": text}],
                         scale="symlog", linear_width=limit)
        return panel


PLOTS = {
    "benchmark": (
        PlotPanel("states of the benchmark plant (32)", "x", "1",
                  (("plant.x1", "x1", SIGNAL), ("plant.x2", "x2", SIGNAL), ("plant.x3", "x3", SIGNAL))),
        PlotPanel("control input", "u", "1", (("controller.u", "u", SIGNAL),)),
        PlotPanel("sliding variable (12)", "sigma = S x", "1", (("controller.sigma", "sigma", SIGNAL),)),
        PlotPanel("lumped uncertainty", "e", "1",
                  (("controller.e_hat", "estimate e_hat", SIGNAL), ("plant.e", "true e", REFERENCE))),
    ),
    "auv": (  # left column the steering plane, right column the diving plane
        PlotPanel("steering: heading", "psi", "rad",
                  (("plant.psi", "psi", SIGNAL), ("sensors.psi_m", "measured psi_m", SIGNAL),
                   ("reference.psi_r", "reference psi_r", REFERENCE))),
        PlotPanel("diving: vertical position (positive up)", "z", "m",
                  (("plant.z", "z", SIGNAL), ("sensors.z_m", "measured z_m", SIGNAL),
                   ("reference.z_r", "reference z_r", REFERENCE))),
        PlotPanel("steering: rudder command", "delta_r", "rad", (("steering.u", "delta_r", SIGNAL),), fin_limit=True),
        PlotPanel("diving: stern-plane command", "delta_s", "rad", (("diving.u", "delta_s", SIGNAL),),
                  fin_limit=True),
        PlotPanel("steering: sliding variable (12)", "sigma_y = S_y (x - x_r)", "1",
                  (("steering.sigma", "sigma_y", SIGNAL),)),
        PlotPanel("diving: sliding variable (12)", "sigma_z = S_z (x - x_r)", "1",
                  (("diving.sigma", "sigma_z", SIGNAL),)),
        PlotPanel("steering: lumped uncertainty", "e_y", "rad",
                  (("steering.e_hat", "estimate e_hat_y", SIGNAL), ("plant.e_y", "true e_y", REFERENCE))),
        PlotPanel("diving: lumped uncertainty", "e_z", "rad",
                  (("diving.e_hat", "estimate e_hat_z", SIGNAL), ("plant.e_z", "true e_z", REFERENCE))),
    ),
}


@dataclass(frozen=True)
class Component:
    """One FMU instance: its element name, FMU name and bound parameters (in binding order).

    ``controller`` is the key of CONTROLLERS for controller components, else None; ``plane``
    the plane it controls (a key of nominal_plane). ``step_size``: the component's own communication step
    [s], a whole multiple of the system's step (written as the OSP step-size hint, ssp/writer.py; the master
    steps the component once per period and holds its outputs in between, auv_cosim.master.plan.step_factors);
    None (every system of the paper): the system's step.
    """

    name: str
    fmu: str
    parameters: tuple = ()
    controller: str | None = None
    plane: str | None = None
    step_size: float | None = None

    @property
    def source(self):
        """The component's URI inside the .ssp archive."""
        return f"resources/{self.fmu}.fmu"


@dataclass(frozen=True)
class System:
    """A system structure: components in Gauss-Seidel order, connections, default experiment.

    connections: (start element, start connector, end element, end connector).
    family: "benchmark" or "auv", the key of OBSERVER_PARAMETERS the controllers take
    their gains from; current: the key of BENCHMARK_CURRENTS or AUV_CURRENTS.
    """

    name: str
    family: str
    current: str
    components: tuple
    connections: tuple
    start_time: float
    stop_time: float
    step_size: float
    summary: str = ""  # the one-line description of a system from outside the table; "" composes it
    title: str = ""  # the plot's title where the summary is longer than a plot text may be; "" the description

    @property
    def description(self):
        """One line: plant, disturbance and controllers."""
        if self.summary:
            return self.summary
        controllers = {c.name: c.controller for c in self.components if c.controller is not None}
        if self.family == "benchmark":
            profile, text = BENCHMARK_CURRENTS[self.current]
            return (f"Third-order benchmark (32), {text} d = {sinusoid_text(*PROFILES[profile])}, "
                    f"{CONTROLLER_TITLES[controllers['controller']]}")
        steering, diving = controllers["steering"], controllers["diving"]
        if steering == diving:
            control = CONTROLLER_TITLES[steering]
        else:
            control = f"{CONTROLLER_TITLES[steering]} steering, {CONTROLLER_TITLES[diving]} diving"
        profile, text = AUV_CURRENTS[self.current]
        return (f"NPS AUV II planes, {AUV_UNCERTAINTY:.0%} uncertainty, {text} "
                f"d = {sinusoid_text(*PROFILES[profile])}, {control}")

    @property
    def plot(self):
        """The plot description of the system (a JSON-ready dict, format in auv_cosim.ssp.writer): its family's
        panels of PLOTS that its FMUs have signals for, two per row, under its description."""
        panels = [panel.description(self) for panel in PLOTS[self.family]]
        return {"format": PLOT_FORMAT, "title": self.title or self.description, "panels_per_row": 2,
                "panels": [panel for panel in panels if panel is not None]}

    def component(self, name):
        """The component called name; KeyError listing the components otherwise."""
        for component in self.components:
            if component.name == name:
                return component
        raise KeyError(f"system {self.name!r} has no component {name!r} "
                       f"(components: {', '.join(c.name for c in self.components)})")


def sinusoid_text(bias, amplitude, omega, phase):
    """bias + amplitude sin(omega t + phase) as text, e.g. '5 sin(1.2 t)'; phase in multiples of pi."""
    turns = Fraction(phase / math.pi).limit_denominator(12)
    phase_text = ""
    if turns:
        sign = "-" if turns < 0 else "+"
        numerator = "" if abs(turns.numerator) == 1 else f"{abs(turns.numerator)} "
        phase_text = f" {sign} {numerator}pi" + (f"/{turns.denominator}" if turns.denominator != 1 else "")
    gain = "" if amplitude == 1.0 else f"{amplitude:g} "
    offset = f"{bias:g} + " if bias else ""
    rate = "t" if omega == 1.0 else f"{omega:g} t"
    return f"{offset}{gain}sin({rate}{phase_text})"


def plane_parameters(a, b, s):
    """Nominal model and surface of a controller: A11..A33, B1..B3, S1..S3 and K of eq. (16)."""
    values = [(f"A{i + 1}{j + 1}", a[i][j]) for i in range(3) for j in range(3)]
    values += [(f"B{i + 1}", b[i]) for i in range(3)]
    values += [(f"S{i + 1}", s[i]) for i in range(3)]
    values.append(("K", paper.K))
    return tuple(values)


def controller_component(name, controller, family, plane):
    """A controller FMU instance on a plane, with the parameters its table entry binds there."""
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}: choose one of {', '.join(CONTROLLERS)}")
    entry = CONTROLLERS[controller]
    return Component(name, entry.fmu, entry.parameters(family, plane), controller, plane)


def _benchmark(current, controller):
    profile = BENCHMARK_CURRENTS[current][0]
    components = (
        Component("plant", "ThirdOrderPlant"),
        Component("current", "OceanCurrent", (("profile_y", profile),)),
        controller_component("controller", controller, "benchmark", "benchmark"),
    )
    connections = tuple(("plant", x, "controller", x) for x in ("x1", "x2", "x3")) + (
        ("controller", "u", "plant", "u"),
        ("current", "d_y", "plant", "d"),
    )
    start, stop, step = BENCHMARK_EXPERIMENT
    return System(f"benchmark-{current}-{controller}", "benchmark", current, components, connections, start, stop, step)


def _auv(current, controller):
    profile = AUV_CURRENTS[current][0]
    surfaces = tuple((f"S_y{i + 1}", s) for i, s in enumerate(paper.SURFACE_Y)) + tuple(
        (f"S_z{i + 1}", s) for i, s in enumerate(paper.SURFACE_Z))
    components = (
        Component("plant", "AuvPlant", (("uncertainty", AUV_UNCERTAINTY),) + surfaces),
        Component("current", "OceanCurrent", (("profile_y", profile), ("profile_z", profile))),
        Component("reference", "Reference"),
        controller_component("steering", controller, "auv", "steering"),
        controller_component("diving", controller, "auv", "diving"),
    )
    connections = []
    for plane, states, fin, disturbance in (("steering", STEERING_STATES, "delta_r", "d_y"),
                                            ("diving", DIVING_STATES, "delta_s", "d_z")):
        for i, state in enumerate(states, start=1):
            connections.append(("plant", state, plane, f"x{i}"))
            connections.append(("reference", f"{state}_r", plane, f"x_r{i}"))
            connections.append(("reference", f"d{state}_r", plane, f"dx_r{i}"))
        connections.append((plane, "u", "plant", fin))
        connections.append(("current", disturbance, "plant", disturbance))
    start, stop, step = AUV_EXPERIMENT
    return System(f"auv-{current}-{controller}", "auv", current, components, tuple(connections), start, stop, step)


def swap_controller(system, component, controller, table=None):
    """The system with ``component`` running ``controller`` instead: the component as the table's sibling
    system of that controller has it (its FMU and the parameters of its variant: the paper's gains in a paper
    system, the fin design in a -fins or npsauv system).

    The sibling is the system named as this one with its controller token (or ``mixed``) replaced by
    ``controller``; a system without one in the table is refused. The component keeps its name and its
    connections (all controller FMUs share the plane interface of auv_cosim.controller_fmu.common.controller); nothing
    else changes but the system's name: the controller token becomes the one controller left, or ``mixed``
    when the controllers differ; if the table already has another system of that name, the name becomes
    ``<system>-<component>-<controller>`` instead, so a derived system never takes a table system's name.
    table: the systems to take the sibling from (default: SYSTEMS); an empty one, as while the table itself is
    made, takes the controller as the paper systems' rule binds it (controller_component).
    """
    old = system.component(component)
    if old.controller is None:
        raise ValueError(f"component {component!r} of {system.name!r} is a {old.fmu}, not a controller")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}: choose one of {', '.join(CONTROLLERS)}")
    tokens = system.name.split("-")
    position = next((k for k, token in enumerate(tokens) if token in (old.controller, "mixed")), None)
    if position is None:
        raise ValueError(f"{system.name!r} names no controller ({old.controller!r} or 'mixed'): no sibling to take "
                         f"{controller!r} from")
    sibling_name = "-".join(tokens[:position] + [controller] + tokens[position + 1:])
    table = SYSTEMS if table is None else table
    if table:
        if sibling_name not in table:
            raise ValueError(f"no system {sibling_name!r} in the table to take {controller!r} for {component!r} of "
                             f"{system.name!r} from")
        new = table[sibling_name].component(component)
    else:
        new = controller_component(old.name, controller, system.family, old.plane)
    components = tuple(new if c.name == component else c for c in system.components)
    controllers = [c.controller for c in components if c.controller is not None]
    tag = controllers[0] if len(set(controllers)) == 1 else "mixed"
    name = "-".join(tokens[:position] + [tag] + tokens[position + 1:])
    derived = replace(system, name=name, components=components)
    if name in table and table[name] != derived:
        derived = replace(derived, name=f"{system.name}-{component}-{controller}")
    return derived


def bind_design(system, path, name):
    """The system renamed name, with a design's parameter set (auv_cosim.design.parameter_set) bound: each
    controller component on the set's plane gets the group its controller's design hook names, the Reference
    the set's reference group. DesignError if the set designs none of the system's controllers."""
    from auv_cosim.design.errors import DesignError
    from auv_cosim.design.parameter_set import PLANT_GROUP, REFERENCE_GROUP, read_parameter_set

    plane, groups = read_parameter_set(path)
    overrides = {c.name: groups[CONTROLLERS[c.controller].design] for c in system.components
                 if c.controller is not None and CONTROLLERS[c.controller].design in groups and c.plane == plane}
    if not overrides:
        raise DesignError(f"system {system.name!r} has no controller on the {plane!r} plane that the set {path} "
                          f"designs (groups: {', '.join(groups)})")
    reference = [c.name for c in system.components if c.fmu == "Reference"]
    if REFERENCE_GROUP in groups and reference:
        overrides[reference[0]] = groups[REFERENCE_GROUP]
    plant = [c.name for c in system.components if c.name == "plant"]
    if PLANT_GROUP in groups and plant:  # the fin the controllers clip for, so that the plant stops there too
        overrides["plant"] = groups[PLANT_GROUP]
    return check_fin_stop(with_parameters(system, overrides, name))


def with_parameters(system, overrides, name):
    """The system renamed ``name``, with parameter values overridden per component.

    overrides: {component name: {parameter: value}}; a parameter not yet bound is added.
    """
    unknown = set(overrides) - {c.name for c in system.components}
    if unknown:
        raise KeyError(f"system {system.name!r} has no component {', '.join(sorted(unknown))}")
    components = []
    for component in system.components:
        changes = dict(overrides.get(component.name, {}))
        if changes:
            kept = tuple((n, v) for n, v in component.parameters if n not in changes)
            component = replace(component, parameters=kept + tuple(changes.items()))
        components.append(component)
    return replace(system, name=name, components=tuple(components))


# --- beside the paper: the -fins systems, designed within the fins -------------------------------------------
# auv-<current>-<controller>-fins: the AUV systems with the plant's fin actuator on, currents scaled to half the
# fin authority, and every controller designed by the one rule of auv_cosim.design.rule. The designs are committed
# as generated files in FINS_DESIGNS (written by `python -m auv_cosim.ssp.fin_designs`, one per current and
# plane): the table reads them and never designs at import (a design takes about 1 s).
FINS_DESIGNS = Path(__file__).resolve().parent / "designs"
FINS_CURRENT_PEAK = 0.175  # rad of equivalent fin: max |d| of every -fins current, half of the 0.349 rad fins
FINS_CONTROLLER_OPTIONS = {"ude": (("anti_windup", True),), "sta": (("anti_windup", True), ("discretisation",
                                                                                             "implicit"))}
FINS_FITS = "verdict: fits the fins"  # the verdict line of a design that fits (auv_cosim.design.text)


def fins_current_scale(current):
    """The factor on a paper current profile that makes its peak |bias| + |amplitude| FINS_CURRENT_PEAK."""
    bias, amplitude, _, _ = PROFILES[AUV_CURRENTS[current][0]]
    return FINS_CURRENT_PEAK / (abs(bias) + abs(amplitude))


def fins_current(current):
    """(bias, amplitude, omega, phase) of a -fins current: the paper profile's shape and frequency, scaled."""
    bias, amplitude, omega, phase = PROFILES[AUV_CURRENTS[current][0]]
    scale = fins_current_scale(current)
    return scale * bias, scale * amplitude, omega, phase


def fins_specification(current, plane):
    """The arguments of auv_cosim.design.rule.plane_design for a -fins design: the plane, the paper current scaled
    by fins_current_scale and the paper's 20 % uncertainty; fins, reference limits, margins: the rule's defaults
    (the AuvPlant's fin actuator, the Reference's 'steps_limited' defaults)."""
    return {"plane": plane, "current": AUV_CURRENTS[current][0], "current_scale": fins_current_scale(current),
            "uncertainty": AUV_UNCERTAINTY}


def fins_design_path(current, plane, suffix):
    """FINS_DESIGNS/fins-<current>-<plane><suffix>: ".ssv" the parameter set, ".txt" the design's printout."""
    return FINS_DESIGNS / f"fins-{current}-{plane}{suffix}"


def designed_controllers():
    """The keys of CONTROLLERS that name a design hook, in table order: the controllers of the -fins and npsauv
    systems."""
    return [key for key, entry in CONTROLLERS.items() if entry.design is not None]


def design_group(groups, current, plane, controller):
    """The parameters the controller's design hook names in a committed design; a group the design does not hold
    is refused by name, with the command that writes it."""
    group = CONTROLLERS[controller].design
    if group not in groups:
        raise TableError(f"controller {controller!r} takes the design group {group!r}, which "
                         f"{fins_design_path(current, plane, '.ssv')} does not hold (groups: {', '.join(groups)}): "
                         f"add it to auv_cosim.design.parameter_set.DESIGN_GROUPS and write the designs with "
                         "python -m auv_cosim.ssp.fin_designs")
    return groups[group]


def fin_stop(designs, current):
    """The plant's fin actuator of a system bound to the designs {plane: groups} of a design current: their
    "plant" group (auv_cosim.design.parameter_set), the one specification of the fin's stop, rate and lag. The
    planes' designs must be for the same fin, and every controller group must clip at that fin's stop (u_limit =
    fin_limit); a mismatch is refused by name."""
    plants = {plane: groups.get("plant") for plane, groups in designs.items()}
    for plane, plant in plants.items():
        if plant is None:
            raise TableError(f"{fins_design_path(current, plane, '.ssv')} has no 'plant' group (the fin it is "
                             "designed for): write the designs with python -m auv_cosim.ssp.fin_designs")
    (first, fin), *others = plants.items()
    for plane, other in others:
        if other != fin:
            raise TableError(f"the {first} and {plane} designs of {current!r} are for different fins: {fin} and {other}")
    return fin


def check_fin_stop(system):
    """The system itself, if every controller that clips its command (u_limit bound) clips where the plant's fins
    stop (fin_limit bound); TableError naming both otherwise."""
    plant = dict(system.component("plant").parameters) if "plant" in {c.name for c in system.components} else {}
    for component in system.components:
        limit = dict(component.parameters).get("u_limit")
        if limit is not None and "fin_limit" in plant and limit != plant["fin_limit"]:
            raise TableError(f"system {system.name}: {component.name}.u_limit = {limit!r} rad, but plant.fin_limit = "
                             f"{plant['fin_limit']!r} rad: the controller would clip at another angle than the fin stops")
    return system


def _fins_groups(current, plane):
    """{group: {variable: value}} of a committed -fins design's .ssv (format: auv_cosim.design.parameter_set)."""
    return _design_groups(fins_design_path(current, plane, ".ssv"), plane)


def _design_groups(path, plane):
    """{group: {variable: value}} of a committed design's .ssv (format: auv_cosim.design.parameter_set)."""
    root = etree.parse(str(path), etree.XMLParser(**SAFE_XML)).getroot()
    if root.get("name") != plane:
        raise ValueError(f"{path}: designs the {root.get('name')!r} plane, not {plane!r}")
    groups = {}
    for name, _, value in read_parameter_values(root, str(path)):
        group, _, variable = name.partition(".")
        groups.setdefault(group, {})[variable] = value
    return groups


def _fins_verdicts(current, path=fins_design_path):
    """'<plane> fits' or '<plane> does not fit the worst case' per plane, from the designs' printouts (named by
    path(current, plane, suffix))."""
    texts = []
    for plane in ("steering", "diving"):
        lines = path(current, plane, ".txt").read_text().splitlines()
        texts.append(f"{plane} {'fits' if lines[-1] == FINS_FITS else 'does not fit the worst case'}")
    return ", ".join(texts)


def _fins_summary(current, controller):
    profile, text = AUV_CURRENTS[current]
    sta = " (implicit)" if controller == "sta" else ""
    return (f"NPS AUV II planes with real fins (+-{nps_auv2.FIN_LIMIT:g} rad, {FIN_RATE_LIMIT:g} rad/s, "
            f"{FIN_TIME_CONSTANT:g} s lag), {AUV_UNCERTAINTY:.0%} uncertainty, {text} scaled x{fins_current_scale(current):.4g} "
            f"to a {FINS_CURRENT_PEAK:g} rad peak (half the fin): d = {sinusoid_text(*fins_current(current))}, "
            f"{CONTROLLER_TITLES[controller]}{sta} designed by auv_cosim.design.rule, u within the fins; shaped "
            f"depth steps; design verdict over +-{AUV_UNCERTAINTY:.0%}: {_fins_verdicts(current)} "
            f"(ssp/designs/fins-{current}-*.txt)")


def _fins_title(current, controller):
    """The -fins system's summary without the fins' numbers, the scaling's reason and the design verdicts."""
    sta = " (implicit)" if controller == "sta" else ""
    return (f"NPS AUV II planes with real fins, {AUV_UNCERTAINTY:.0%} uncertainty, {AUV_CURRENTS[current][1]} scaled "
            f"x{fins_current_scale(current):.4g}: d = {sinusoid_text(*fins_current(current))}, "
            f"{CONTROLLER_TITLES[controller]}{sta} designed within the fins")


def _fins(current, controller):
    """auv-<current>-<controller>-fins: the AUV system with the fin actuator, the scaled current and the designs.

    The steering and diving controllers take their plane's design group (with the options of
    FINS_CONTROLLER_OPTIONS), the plant the designed surfaces (so e_y, e_z are the e each controller sees). The
    depth reference is the diving design's 'steps_limited' one; the heading stays the paper's 0.5 sin(0.1 t),
    whose peaks (rate 0.05 rad/s, acceleration 0.005 rad/s2, jerk 0.0005 rad/s3) are the heading limits the
    steering design assumes, so it is one of the references its budget covers.
    """
    groups = {plane: _fins_groups(current, plane) for plane in ("steering", "diving")}
    options = dict(FINS_CONTROLLER_OPTIONS.get(controller, ()))
    surfaces = {f"S_{tag}{i}": groups[plane]["signdo"][f"S{i}"]  # the design's surface, shared by its SMC groups
                for tag, plane in (("y", "steering"), ("z", "diving")) for i in (1, 2, 3)}
    bias, amplitude, omega, phase = fins_current(current)
    sine = {f"{key}_{tag}": value for tag in ("y", "z") for key, value in
            (("profile", "sine"), ("bias", bias), ("amplitude", amplitude), ("omega", omega), ("phase", phase))}
    overrides = {"plant": fin_stop(groups, current) | surfaces, "current": sine,
                 "reference": groups["diving"]["reference"],
                 "steering": design_group(groups["steering"], current, "steering", controller) | options,
                 "diving": design_group(groups["diving"], current, "diving", controller) | options}
    system = with_parameters(_auv(current, controller), overrides, f"auv-{current}-{controller}-fins")
    return check_fin_stop(replace(system, summary=_fins_summary(current, controller),
                                  title=_fins_title(current, controller)))


def _fins_table():
    """Every -fins system; none (with a warning naming the command) while the designs are not written yet."""
    if not all(fins_design_path(c, p, s).is_file() for c in AUV_CURRENTS for p in ("steering", "diving")
               for s in (".ssv", ".txt")):
        warnings.warn(f"the -fins systems are left out: their designs are missing from {FINS_DESIGNS}; write them "
                      "with python -m auv_cosim.ssp.fin_designs")
        return []
    return [(f"auv-{current}-{key}-fins", functools.partial(_fins, current, key)) for current in AUV_CURRENTS
            for key in designed_controllers() if "auv" in CONTROLLERS[key].families]


# --- beside the paper: the npsauv systems, the linear designs on the nonlinear 6-DOF vehicle ---------------------
# npsauv-<current>-<controller>: the -fins controllers (the same designs of ssp/designs/, the same options) flying
# the nonlinear NpsAuv (plant_fmu/npsauv/model.py) through water that moves: no model uncertainty is added, the
# 6-DOF vehicle itself is what the 3-state planes leave out (heave, roll, surge, the couplings). The propeller
# holds the trim shaft speed (NpsAuv's default n, 152.4 rad/s): there is no surge loop.
NPSAUV_EXPERIMENT = (0.0, 100.0, 1e-3)  # (start, stop, step) [s]: the -fins systems' horizon and step
NPSAUV_BEAM_SPEED = 0.5  # m/s: a typical ocean current (0.1-1 m/s), flowing east, across a vehicle heading north
NPSAUV_PAPER_SCALE = NPSAUV_BEAM_SPEED / PROFILES["fast1"][1]  # (50) 2.5 sin(t + pi/2), read in m/s, to 0.5 m/s


@dataclass(frozen=True)
class NpsAuvCurrent:
    """A physical current of the npsauv systems: its text, the OceanCurrent's Vc/beta_c/wc parameters and the
    -fins current whose designs the controllers take (the design current with the closest time scale)."""

    text: str  # for the system description
    label: str  # a few words, for the plot's title
    parameters: tuple  # ((OceanCurrent parameter, value), ...); unbound ones keep the FMU's defaults
    design: str  # key of AUV_CURRENTS: the controllers bind ssp/designs/fins-<design>-<plane>.ssv


NPSAUV_CURRENTS = {
    "beam": NpsAuvCurrent(f"a steady {NPSAUV_BEAM_SPEED:g} m/s beam current flowing east",
                          f"a steady {NPSAUV_BEAM_SPEED:g} m/s beam current",
                          (("Vc_profile", "constant"), ("Vc_mean", NPSAUV_BEAM_SPEED),
                           ("beta_c_profile", "constant"), ("beta_c_mean", math.pi / 2), ("wc_profile", "none")),
                          "slow"),
    "gm": NpsAuvCurrent(f"a seeded Gauss-Markov current around it (speed {NPSAUV_BEAM_SPEED:g} +- 0.4 m/s, std 0.1 "
                        "m/s, 60 s; direction east +- 0.5 rad, std 0.2 rad, 120 s; seed 1)",
                        f"a Gauss-Markov current around {NPSAUV_BEAM_SPEED:g} m/s east (seed 1)",
                        (("Vc_profile", "gauss_markov"), ("Vc_mean", NPSAUV_BEAM_SPEED), ("Vc_std", 0.1),
                         ("Vc_time_constant", 60.0), ("Vc_limit", 0.4),
                         ("beta_c_profile", "gauss_markov"), ("beta_c_mean", math.pi / 2), ("beta_c_std", 0.2),
                         ("beta_c_time_constant", 120.0), ("beta_c_limit", 0.5), ("wc_profile", "none"),
                         ("seed", 1)),
                        "slow"),
    "fast1": NpsAuvCurrent(f"the beam current of (50) read in m/s and scaled x{NPSAUV_PAPER_SCALE:g}: Vc = "
                           f"{sinusoid_text(*(NPSAUV_PAPER_SCALE * PROFILES['fast1'][0], NPSAUV_BEAM_SPEED, *PROFILES['fast1'][2:]))} "
                           "m/s towards the east (an oscillating current, as under waves)",
                           f"the beam current of (50), {NPSAUV_BEAM_SPEED:g} m/s amplitude",
                           (("Vc_profile", "sine"), ("Vc_mean", 0.0), ("Vc_amplitude", NPSAUV_BEAM_SPEED),
                            ("Vc_omega", PROFILES["fast1"][2]), ("Vc_phase", PROFILES["fast1"][3]),
                            ("beta_c_profile", "constant"), ("beta_c_mean", math.pi / 2), ("wc_profile", "none")),
                           "fast1"),
}
# The systems' controllers: the -fins table's, and UDE steering with STA diving as in auv-fast2-mixed.
NPSAUV_CONTROLLERS = {key: (key, key) for key in designed_controllers() if "auv" in CONTROLLERS[key].families}
NPSAUV_CONTROLLERS["mixed"] = ("ude", "sta")

NPSAUV_PLOT_PANELS = (  # left column the steering plane, right column the diving plane
    PlotPanel("steering: heading", "psi", "rad",
              (("plant.psi", "psi", SIGNAL), ("sensors.psi_m", "measured psi_m", SIGNAL),
               ("reference.psi_r", "reference psi_r", REFERENCE))),
    PlotPanel("diving: vertical position (positive up)", "z_up", "m",
              (("plant.z_up", "z_up = -z", SIGNAL), ("sensors.z_m", "measured z_m", SIGNAL),
               ("reference.z_r", "reference z_r", REFERENCE))),
    PlotPanel("steering: rudder", "delta_r", "rad", (("steering.u", "command", SIGNAL),
                                                     ("plant.delta_r_applied", "applied", SIGNAL)), fin_limit=True),
    PlotPanel("diving: stern planes", "delta_s", "rad", (("diving.u", "command", SIGNAL),
                                                         ("plant.delta_s_applied", "applied", SIGNAL)), fin_limit=True),
    PlotPanel("roll the rudder induces", "phi", "rad", (("plant.phi", "phi", SIGNAL),)),
    PlotPanel("surge speed over ground (trim u0 = 1.8288 m/s)", "u", "m/s", (("plant.u", "u", SIGNAL),)),
    PlotPanel("steering: sliding variable (12)", "sigma_y = S_y (x - x_r)", "1",
              (("steering.sigma", "sigma_y", SIGNAL),)),
    PlotPanel("diving: sliding variable (12)", "sigma_z = S_z (x - x_r)", "1", (("diving.sigma", "sigma_z", SIGNAL),)),
)
PLOTS["npsauv"] = NPSAUV_PLOT_PANELS


def _npsauv_control(controller):
    """The controllers of an npsauv system, as text."""
    titles = [CONTROLLER_TITLES[key] + (" (implicit)" if key == "sta" else "") for key in NPSAUV_CONTROLLERS[controller]]
    return titles[0] if titles[0] == titles[1] else f"{titles[0]} steering, {titles[1]} diving"


def _npsauv_title(current, controller):
    """The npsauv system's summary in short: the vehicle, its current and its controllers."""
    return (f"Nonlinear 6-DOF NPS AUV II with real fins in {NPSAUV_CURRENTS[current].label}; "
            f"{_npsauv_control(controller)} of the -fins designs")


def _npsauv_summary(current, controller):
    control = _npsauv_control(controller)
    entry = NPSAUV_CURRENTS[current]
    return (f"Nonlinear 6-DOF NPS AUV II (NpsAuv, MSS npsauv.m 2019 corrected) with real fins (+-"
            f"{nps_auv2.FIN_LIMIT:g} rad, {FIN_RATE_LIMIT:g} rad/s, {FIN_TIME_CONSTANT:g} s lag), propeller at trim, "
            f"in {entry.text}; {control} of the -fins designs ssp/designs/fins-{entry.design}-*.ssv, u within the "
            "fins; shaped depth steps, heading 0.5 sin(0.1 t)")


def _npsauv(current, controller):
    """npsauv-<current>-<controller>: the -fins controllers on the NpsAuv, the current as moving water.

    Each plane's controller takes the design group of its -fins design current (with FINS_CONTROLLER_OPTIONS),
    x1..x3 from the plant's plane outputs (steering v, r, psi; diving q, theta, z_up) and x_r, dx_r from the
    Reference, whose depth is the diving design's 'steps_limited' one as in the -fins systems; the fins go to
    delta_r and delta_s, the current's Vc, beta_c, wc to the plant.
    """
    from auv_cosim.plant_fmu.npsauv.fmu import PLANE_OUTPUTS

    entry = NPSAUV_CURRENTS[current]
    groups = {plane: _fins_groups(entry.design, plane) for plane in ("steering", "diving")}
    controllers = dict(zip(("steering", "diving"), NPSAUV_CONTROLLERS[controller]))
    plant = tuple(fin_stop(groups, entry.design).items())  # the -fins designs' fin actuator, on every fin
    components = [Component("plant", "NpsAuv", plant), Component("current", "OceanCurrent", entry.parameters),
                  Component("reference", "Reference", tuple(groups["diving"]["reference"].items()))]
    connections = []
    for plane, fin, reference_states in (("steering", "delta_r", STEERING_STATES), ("diving", "delta_s", DIVING_STATES)):
        key = controllers[plane]
        bound = design_group(groups[plane], entry.design, plane, key) | dict(FINS_CONTROLLER_OPTIONS.get(key, ()))
        components.append(Component(plane, CONTROLLERS[key].fmu, tuple(bound.items()), key, plane))
        for i, (state, reference) in enumerate(zip(PLANE_OUTPUTS[plane], reference_states), start=1):
            connections += [("plant", state, plane, f"x{i}"), ("reference", f"{reference}_r", plane, f"x_r{i}"),
                            ("reference", f"d{reference}_r", plane, f"dx_r{i}")]
        connections.append((plane, "u", "plant", fin))
    connections += [("current", name, "plant", name) for name in ("Vc", "beta_c", "wc")]
    start, stop, step = NPSAUV_EXPERIMENT
    return check_fin_stop(System(f"npsauv-{current}-{controller}", "npsauv", current, tuple(components),
                                 tuple(connections), start, stop, step, summary=_npsauv_summary(current, controller),
                                 title=_npsauv_title(current, controller)))


def _npsauv_table():
    """Every npsauv system; none (with the -fins systems' warning) while the designs are not written yet."""
    if not all(fins_design_path(c.design, p, ".ssv").is_file() for c in NPSAUV_CURRENTS.values()
               for p in ("steering", "diving")):
        return []
    return [(f"npsauv-{current}-{controller}", functools.partial(_npsauv, current, controller))
            for current in NPSAUV_CURRENTS for controller in NPSAUV_CONTROLLERS]


# --- beside the paper: the -sensors systems, the -fins controllers sampled at 20 Hz on measured states ---------------
# auv-<current>-<controller>-sensors and npsauv-beam-<controller>-sensors (issue 22): the -fins (npsauv-beam) system
# itself, with one AuvSensors component between the plant and the controllers. The controllers read the sensor's
# outputs, never the plant's; the plant's true states are still the system's outputs (the RMS is judged on them).
# The sensor keeps its defaults (plant_fmu/auv_sensors/README.md: 0.2 deg heading and 2 cm depth white noise, every
# channel sampled at 20 Hz from the 1 ms base step, no bias, quantisation or latency) with its seed bound; the
# controllers step at SENSORS_CONTROLLER_STEP (the OSP step-size hint), so each holds its fin command between samples.
SENSORS_CONTROLLER_STEP = 0.05  # s: the controllers' own communication step, 20 Hz (50 base steps of 1 ms)
SENSORS_SEED = 1  # the AuvSensors seed every -sensors system binds (channel i draws with seed + i)
SENSORS_NPSAUV_CURRENTS = ("beam",)  # the npsauv currents with a -sensors system: the beam current of issue 22
SENSORS_INTEGRAL = True  # the -sensors designs give the three SMCs the integral sliding surface (issue 22)
SENSORS_DESIGNED = ("auv-cosim design at the controllers' 20 Hz with the sensors' latency and noise, the SMCs with "
                    "the integral sliding surface")


def sensors_specification(current, plane):
    """The arguments of auv_cosim.design.rule.plane_design for a -sensors design: the -fins specification of the
    design current (fins_specification) and what the controllers measure: their sample period
    SENSORS_CONTROLLER_STEP, the AuvSensors defaults' latency (the largest of the plane's three channels, in base
    steps of the AUV systems' step) and noise (each channel's noise_std, on x1, x2, x3), and the integral sliding
    surface (SENSORS_INTEGRAL)."""
    from auv_cosim import registry
    from auv_cosim.vehicle.experiments import AUV_EXPERIMENT

    sensor = registry.fmu("AuvSensors").defaults()
    channels = {"steering": STEERING_STATES, "diving": DIVING_STATES}[plane]
    return fins_specification(current, plane) | {
        "sample_period": SENSORS_CONTROLLER_STEP, "integral": SENSORS_INTEGRAL,
        "latency": max(sensor[f"{name}_latency"] for name in channels) * AUV_EXPERIMENT.step,
        "noise": tuple(sensor[f"{name}_noise_std"] for name in channels)}


def sensors_design_path(current, plane, suffix):
    """FINS_DESIGNS/sensors-<current>-<plane><suffix>: a -sensors design (".ssv" the set, ".txt" its printout)."""
    return FINS_DESIGNS / f"sensors-{current}-{plane}{suffix}"


def _sensors_designs_written():
    return all(sensors_design_path(c, p, s).is_file() for c in AUV_CURRENTS for p in ("steering", "diving")
               for s in (".ssv", ".txt"))


def _with_sensors(system, name):
    """The system renamed name, with AuvSensors (component "sensors", after the reference, before the controllers:
    in Gauss-Seidel order it measures the plant's new states and the controllers read that measurement) fed by the
    plant's plane states, every controller's x1..x3 rewired to the sensor's outputs and stepped at
    SENSORS_CONTROLLER_STEP."""
    plane_states = {"steering": STEERING_STATES, "diving": DIVING_STATES}
    read = [(plane, end, output) for start, output, plane, end in system.connections
            if start == "plant" and end in ("x1", "x2", "x3")]  # (controller, its input, the plant output it reads)
    channel = {(plane, end): plane_states[system.component(plane).plane][int(end[1]) - 1] for plane, end, _ in read}
    connections = [c for c in system.connections if (c[2], c[3]) not in channel or c[0] != "plant"]
    connections += [("plant", output, "sensors", channel[plane, end]) for plane, end, output in read]
    connections += [("sensors", f"{channel[plane, end]}_m", plane, end) for plane, end, _ in read]
    first_controller = next(k for k, c in enumerate(system.components) if c.controller is not None)
    components = (system.components[:first_controller]
                  + (Component("sensors", "AuvSensors", (("seed", SENSORS_SEED),)),)
                  + tuple(replace(c, step_size=SENSORS_CONTROLLER_STEP) if c.controller is not None else c
                          for c in system.components[first_controller:]))
    from auv_cosim.plant_fmu.auv_sensors.model import DEPTH_NOISE, HEADING_NOISE, SAMPLE_PERIOD

    summary = (f"{system.description}; measured by AuvSensors (white noise {math.degrees(HEADING_NOISE):g} deg on "
               f"the heading, {DEPTH_NOISE * 100:g} cm on the depth, sampled at {1 / SAMPLE_PERIOD:g} Hz, seed "
               f"{SENSORS_SEED}), the controllers at {1 / SENSORS_CONTROLLER_STEP:g} Hz")
    title = f"{system.title or system.description}, on sensors at {1 / SENSORS_CONTROLLER_STEP:g} Hz"
    return replace(system, name=name, components=tuple(components), connections=tuple(connections),
                   summary=summary, title=title)


def _sensors_table(builders):
    """Every -sensors system: one per -fins system and per npsauv system of SENSORS_NPSAUV_CURRENTS whose
    controller is a designed one (no mixed), built from its twin's builder (a twin that fails fails it too) with the
    -sensors designs of the twin's design current; none (with a warning naming the command) while those designs are
    not written yet."""
    if not _sensors_designs_written():
        warnings.warn(f"the -sensors systems are left out: their designs are missing from {FINS_DESIGNS}; write them "
                      "with python -m auv_cosim.ssp.fin_designs")
        return []
    twins = {name: build for name, build in builders}
    names = {name: name.split("-")[1] for name in twins if name.endswith("-fins")}
    names |= {f"npsauv-{current}-{key}": NPSAUV_CURRENTS[current].design for current in SENSORS_NPSAUV_CURRENTS
              for key in designed_controllers() if f"npsauv-{current}-{key}" in twins}
    return [(_sensors_name(name), functools.partial(_sensors, twins[name], _sensors_name(name), design))
            for name, design in names.items()]


def _sensors_name(twin):
    """auv-<current>-<controller>-fins -> auv-<current>-<controller>-sensors; npsauv-beam-<c> -> npsauv-beam-<c>-sensors."""
    return f"{twin.removesuffix('-fins')}-sensors"


def _sensors(build_twin, name, design_current):
    return _with_sensors_designs(_with_sensors(build_twin(), name), design_current)


def _with_sensors_designs(system, current):
    """The system with the -sensors designs of the design current bound as the -fins designs are: each controller
    its plane's design group (with FINS_CONTROLLER_OPTIONS), an AuvPlant the designed surfaces (its e_y, e_z), the
    plant the designs' fin and the Reference the diving design's reference group."""
    groups = {plane: _design_groups(sensors_design_path(current, plane, ".ssv"), plane)
              for plane in ("steering", "diving")}
    overrides = {"plant": dict(fin_stop(groups, current)), "reference": groups["diving"]["reference"]}
    if "S_y1" in dict(system.component("plant").parameters):
        overrides["plant"] |= {f"S_{tag}{i}": groups[plane]["signdo"][f"S{i}"]
                               for tag, plane in (("y", "steering"), ("z", "diving")) for i in (1, 2, 3)}
    for component in system.components:
        if component.controller is not None:
            overrides[component.name] = (design_group(groups[component.plane], current, component.plane,
                                                      component.controller)
                                         | dict(FINS_CONTROLLER_OPTIONS.get(component.controller, ())))
    designed = with_parameters(system, overrides, system.name)
    summary = (system.summary.replace(f"{_fins_verdicts(current)} (ssp/designs/fins-{current}-*.txt)",
                                      f"{_fins_verdicts(current, sensors_design_path)} "
                                      f"(ssp/designs/sensors-{current}-*.txt)")
               .replace(f"of the -fins designs ssp/designs/fins-{current}-", f"of the -sensors designs "
                                                                             f"ssp/designs/sensors-{current}-")
               + f"; designed for it ({SENSORS_DESIGNED})")
    title = system.title.replace("designed within the fins", "designed for the fins and sensors").replace(
        "of the -fins designs", "of the -sensors designs")
    return check_fin_stop(replace(designed, summary=summary, title=title))


class TableError(ValueError):
    """A system of the table that cannot be built from its entries; the message names the entry and the fix."""


def _builders():
    """[(system name, build)] of every system of the table, in table order, each built only when asked for."""
    builders = [(f"benchmark-{current}-{key}", functools.partial(_benchmark, current, key))
                for current in BENCHMARK_CURRENTS for key, entry in CONTROLLERS.items() if "benchmark" in entry.families]
    builders += [(f"auv-{current}-{key}", functools.partial(_auv, current, key))
                 for current in AUV_CURRENTS for key, entry in CONTROLLERS.items() if "auv" in entry.families]
    # The mixed case: STA-SMC on the diving plane, UDE-SMC on steering, under the fastest current.
    builders.append(("auv-fast2-mixed", lambda: swap_controller(_auv("fast2", "sta"), "steering", "ude", table={})))
    builders += _fins_table()
    builders += _npsauv_table()
    builders += _sensors_table(builders)
    return builders


class SystemTable(Mapping):
    """{system name: System} of the scenario table, built on first use. A system whose entry cannot be built
    (a controller entry whose parameters fail, a design group that is missing) is left out of the mapping and
    its error kept in ``problems`` ({name: message}), so that one bad entry breaks only its own systems:
    asking for one raises TableError with its message, listing the others works."""

    def __init__(self):
        self._systems = None
        self._problems = {}

    @property
    def problems(self):
        """{system name: message} of the systems left out (the table is built first)."""
        self._table()
        return self._problems

    def _table(self):
        if self._systems is None:
            systems, problems = {}, {}
            for name, build in _builders():
                if name in systems or name in problems:
                    raise RuntimeError(f"two systems in the table are named {name!r}")
                try:
                    system = build()
                except (TableError, ValueError, KeyError, TypeError) as error:
                    problems[name] = f"system {name}: {error}"
                    continue
                if system.name != name:
                    raise RuntimeError(f"the table's builder of {name!r} made a system named {system.name!r}")
                systems[name] = system
            self._systems, self._problems = systems, problems
        return self._systems

    def __getitem__(self, name):
        table = self._table()
        if name not in table and name in self._problems:
            raise TableError(self._problems[name])
        return table[name]

    def __iter__(self):
        return iter(self._table())

    def __len__(self):
        return len(self._table())


SYSTEMS = SystemTable()
