"""Which runs a report simulates: the paper's sets, the readings, the two modes and the plan.

The controllers and currents of the paper are declared here, explicitly, as THE PAPER's
sets (PAPER_CONTROLLERS, PAPER_BENCHMARK_CURRENTS, PAPER_AUV_CURRENTS): a controller or a
current added to the scenario table (auv_cosim.ssp.scenarios) can be simulated with
`auv-cosim run`, but enters no run, claim or verdict of the report. Names, labels and
texts of controllers and currents are read from that table.

Readings and settings (README, "Readings of the paper"):
- "default": the archives as built: signDO K1 in the input domain, STA K3, K4 in
  the sigma domain (through (S B)^-1), no fin limit; benchmark h = 1e-4, 40 s;
  AUV h = 1e-3, 100 s, 20 % uncertainty.
- "sta-input" / "sta-printed": STA gains in the input / printed domain;
  "signdo-sigma": signDO K1 through (S B)^-1; "fin-saturation": the plant clamps
  both fins to +-0.349 rad (controllers unchanged).
- "nominal": no current, no uncertainty; the references are trajectories of the
  nominal planes, so its tracking error is the floor (shown in the tables, judged by no claim).
- step-size variants: the same archive with another communication step.
"""
import dataclasses

from auv_cosim.plant_fmu.ocean_current.model import PROFILES
from auv_cosim.vehicle import nps_auv2
from auv_cosim.study.run_metrics import reference_parameters
from auv_cosim.ssp.scenarios import AUV_CURRENTS, BENCHMARK_CURRENTS, CONTROLLER_TITLES, CONTROLLERS, SYSTEMS, \
    sinusoid_text

# THE PAPER's sets: what the report simulates and judges, whatever else the scenario table holds.
PAPER_CONTROLLERS = ("signdo", "ude", "sta")  # signDO-SMC (21), UDE-SMC (26), STA-SMC (31)
PAPER_BENCHMARK_CURRENTS = ("slow", "fast")  # section 3.2.4: d = sin(0.2 t), 5 sin(1.2 t)
PAPER_AUV_CURRENTS = ("slow", "fast1", "fast2")  # section 6: the currents (49), (50), (51)
PAPER_FAST_CURRENTS = ("fast1", "fast2")  # the "fast and high magnitude" currents (50), (51)
MIXED_CURRENT = "fast2"  # the table's mixed system auv-fast2-mixed: UDE-SMC steering, STA-SMC diving
# Beside the paper: every other controller the table runs on the AUV (the LQI baseline, ...) is simulated
# under the paper's currents and shown next to the paper's controllers, judged by no claim.
BASELINE_CONTROLLERS = tuple(key for key, entry in CONTROLLERS.items()
                             if key not in PAPER_CONTROLLERS and "auv" in entry.families)


def _without_equation(title):
    """'signDO-SMC (21)' -> 'signDO-SMC': the report names a controller without its equation number."""
    return title.rsplit(" (", 1)[0]


LABELS = {controller: _without_equation(title) for controller, title in CONTROLLER_TITLES.items()}
BENCHMARK_DISTURBANCES = {tag: sinusoid_text(*PROFILES[profile])  # e.g. "5 sin(1.2 t)"
                          for tag, (profile, _) in BENCHMARK_CURRENTS.items()}
AUV_CURRENT_TEXTS = {tag: text for tag, (_, text) in AUV_CURRENTS.items()}  # e.g. "fast current (50)"


def label(controller):
    """The report's name of a controller, e.g. 'STA-SMC'; a system tag such as 'mixed' names itself."""
    return LABELS.get(controller, controller)


READINGS = {  # name: (text, controller parameter overrides, {component: parameter overrides})
    "default": ("archive readings: signDO K1 input domain, STA K3/K4 sigma domain, no fin limit", {}, {}),
    "sta-input": ("STA K3, K4 in the input domain (u_n = sign(SB) w)", {"sta": (("gain_domain", "input"),)}, {}),
    "sta-printed": ("STA K3, K4 as printed (u_n = w)", {"sta": (("gain_domain", "printed"),)}, {}),
    "signdo-sigma": ("signDO K1 in the sigma domain (u_n = (SB)^-1 w)", {"signdo": (("gain_domain", "sigma"),)}, {}),
    "fin-saturation": (f"plant fins clamped to +-{nps_auv2.FIN_LIMIT:g} rad", {}, {"plant": (("fin_saturation", True),)}),
    "nominal": ("no current, no uncertainty (the reference is a trajectory of the nominal planes: the tracking "
                "floor)", {},
                {"plant": (("uncertainty", 0.0),), "current": (("profile_y", "none"), ("profile_z", "none"))}),
}


@dataclasses.dataclass(frozen=True)
class Run:
    """One co-simulation: a system of the table under a reading, step and horizon."""

    family: str  # "benchmark" or "auv"
    scenario: str  # disturbance / current tag of the system name
    controller: str  # signdo, ude, sta or mixed
    reading: str = "default"
    step: float = None
    stop_time: float = None

    @property
    def system(self):
        return f"{self.family}-{self.scenario}-{self.controller}"

    @property
    def key(self):
        return f"{self.system}@{self.reading}@h={self.step:g}@T={self.stop_time:g}"

    def overrides(self):
        """{component name: ((parameter, value), ...)} of the reading."""
        _, controllers, components = READINGS[self.reading]
        result = dict(components)
        for component in SYSTEMS[self.system].components:
            if component.controller in controllers:
                result[component.name] = controllers[component.controller]
        return result

    @property
    def cost(self):
        """Rough relative cost: steps times components."""
        return self.stop_time / self.step * len(SYSTEMS[self.system].components)


@dataclasses.dataclass(frozen=True)
class Mode:
    """Horizons, steps and variants of one report: the full one or --quick."""

    name: str
    benchmark_stop: float
    benchmark_step: float
    benchmark_coarse_steps: tuple  # other steps, all controllers, both disturbances
    benchmark_readings: tuple
    auv_stop: float
    auv_step: float
    auv_readings: tuple  # (reading, scenarios, controllers)
    step_effect: tuple  # (scenario, stop time, steps) of the AUV step-size comparison
    fin_saturation: tuple  # (scenarios, controllers)


FULL = Mode("full", 40.0, 1e-4, (1e-3, 1e-2), ("sta-input", "signdo-sigma"), 100.0, 1e-3,
            (("sta-input", PAPER_AUV_CURRENTS, ("sta",)), ("sta-printed", ("slow",), ("sta",))),
            ("fast2", 100.0, (1e-3, 1e-4)), (PAPER_AUV_CURRENTS, PAPER_CONTROLLERS))
QUICK = Mode("quick", 10.0, 1e-4, (1e-3,), ("sta-input",), 30.0, 1e-3,
             (("sta-input", ("slow", "fast2"), ("sta",)), ("sta-printed", ("slow",), ("sta",))),
             ("fast2", 10.0, (1e-3, 1e-4)), (("fast2",), PAPER_CONTROLLERS))


def _benchmark_runs(mode):
    """Every paper controller under both disturbances at every step, and under the benchmark readings."""
    runs = []
    for scenario in PAPER_BENCHMARK_CURRENTS:
        for controller in PAPER_CONTROLLERS:
            for step in (mode.benchmark_step,) + mode.benchmark_coarse_steps:
                runs.append(Run("benchmark", scenario, controller, "default", step, mode.benchmark_stop))
            for reading in mode.benchmark_readings:
                if controller in READINGS[reading][1]:
                    runs.append(Run("benchmark", scenario, controller, reading, mode.benchmark_step,
                                    mode.benchmark_stop))
    return runs


def _auv_runs(mode):
    """The paper's AUV runs, the mixed system, the table's other controllers, the readings, the step comparison,
    fin saturation, nominal."""
    runs = [Run("auv", scenario, controller, "default", mode.auv_step, mode.auv_stop)
            for scenario in PAPER_AUV_CURRENTS for controller in PAPER_CONTROLLERS]
    runs.append(Run("auv", MIXED_CURRENT, "mixed", "default", mode.auv_step, mode.auv_stop))
    runs += [Run("auv", scenario, controller, "default", mode.auv_step, mode.auv_stop)
             for scenario in PAPER_AUV_CURRENTS for controller in BASELINE_CONTROLLERS]
    for reading, scenarios, controllers in mode.auv_readings:
        runs += [Run("auv", s, c, reading, mode.auv_step, mode.auv_stop) for s in scenarios for c in controllers]
    scenario, stop, steps = mode.step_effect
    runs += [Run("auv", scenario, c, "default", h, stop) for h in steps for c in PAPER_CONTROLLERS]
    scenarios, controllers = mode.fin_saturation
    runs += [Run("auv", s, c, "fin-saturation", mode.auv_step, mode.auv_stop) for s in scenarios for c in controllers]
    runs += [Run("auv", "slow", c, "nominal", mode.auv_step, mode.auv_stop) for c in PAPER_CONTROLLERS]
    return runs


def plan_runs(mode):
    """Every run of a report, without duplicates, in a stable order."""
    return list(dict.fromkeys(_benchmark_runs(mode) + _auv_runs(mode)))


# --- the reference trajectories of the AUV systems ------------------------------------------------------

def reference_amplitudes():
    """Scale of each plane's reference: depth step height [m], heading amplitude [rad] (of the AUV systems)."""
    return {"diving": abs(reference_parameters("auv-slow-sta", "depth")["amplitude"]),
            "steering": abs(reference_parameters("auv-slow-sta", "heading")["amplitude"])}
