"""The co-simulation master (auv_cosim.master) against the monolithic model, continuous ODEs and closed forms."""
import math
import textwrap
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pytest
from fmpy.util import read_csv
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from auv_cosim.vehicle import paper_gains as paper
from auv_cosim.vehicle import nps_auv2
from auv_cosim.plant_fmu.ocean_current.model import PROFILES
from auv_cosim import cli
from auv_cosim.master import CosimError, simulate
from auv_cosim.study.monolithic import model_description_defaults, simulate_monolithic
from auv_cosim.ssp_format.reader import SspError, read_ssp

BENCHMARK_SYSTEMS = [f"benchmark-{c}-{k}" for c in ("slow", "fast") for k in ("signdo", "ude", "sta")]
AUV_SYSTEMS = [f"auv-{c}-{k}" for c in ("slow", "fast1", "fast2") for k in ("signdo", "ude", "sta")] + \
    ["auv-fast2-mixed"]

# eq. (32) with the section 3.2.4 surface
A_CHAIN = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
B_CHAIN = (0.0, 0.0, 1.0)
S_BENCH = (1.0, 0.96, 0.2)


# -- writing small .ssp archives -------------------------------------------------------------------
ROOT_OPEN = ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
             'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
             'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
             'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="test">')


def parameter_set(values):
    """ssv:ParameterSet with (name, type, value) entries."""
    items = "".join(f'<ssv:Parameter name={quoteattr(n)}><ssv:{k} value={quoteattr(str(v))}/></ssv:Parameter>'
                    for n, k, v in values)
    return f'<ssv:ParameterSet version="1.0" name="set"><ssv:Parameters>{items}</ssv:Parameters></ssv:ParameterSet>'


def ssd(components, connections, start=0.0, stop=1.0, step=1e-3):
    """SSD text. components: (name, fmu, [(connector, kind)], inline [(n, type, v)] or an .ssv path)."""
    parts = ['<?xml version="1.0" encoding="UTF-8"?>', ROOT_OPEN, '<ssd:System name="test"><ssd:Elements>']
    for name, fmu, connectors, parameters in components:
        parts.append(f'<ssd:Component name={quoteattr(name)} source="resources/{fmu}.fmu"><ssd:Connectors>')
        parts += [f'<ssd:Connector name="{c}" kind="{k}"><ssc:Real/></ssd:Connector>' for c, k in connectors]
        parts.append('</ssd:Connectors>')
        if isinstance(parameters, str):
            parts.append(f'<ssd:ParameterBindings><ssd:ParameterBinding source="{parameters}"/></ssd:ParameterBindings>')
        elif parameters:
            parts.append('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                         f'{parameter_set(parameters)}</ssd:ParameterValues></ssd:ParameterBinding>'
                         '</ssd:ParameterBindings>')
        parts.append('</ssd:Component>')
    parts.append('</ssd:Elements><ssd:Connections>')
    for (a, b, c, d, *transform) in connections:
        body = (f'<ssc:LinearTransformation factor="{transform[0][0]!r}" offset="{transform[0][1]!r}"/>'
                if transform else '')
        parts.append(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                     f'endConnector="{d}">{body}</ssd:Connection>')
    parts.append('</ssd:Connections></ssd:System>')
    parts.append(f'<ssd:DefaultExperiment startTime="{start!r}" stopTime="{stop!r}"><ssd:Annotations>'
                 '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
                 f'<osp:FixedStepAlgorithm baseStepSize="{step!r}"/></osp:Algorithm></ssc:Annotation>'
                 '</ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>')
    return "\n".join(parts)


def write_ssp(path, text, fmus, fmu_dir, extra=()):
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", text)
        for fmu in fmus:
            archive.write(Path(fmu_dir) / f"{fmu}.fmu", f"resources/{fmu}.fmu")
        for name, data in extra:
            archive.writestr(name, data)
    return path


def controller_parameters(a, b, s, **extra):
    values = [(f"A{i + 1}{j + 1}", "Real", a[i][j]) for i in range(3) for j in range(3)]
    values += [(f"B{i + 1}", "Real", b[i]) for i in range(3)] + [(f"S{i + 1}", "Real", s[i]) for i in range(3)]
    return values + [(k, "String" if isinstance(v, str) else "Real", v) for k, v in extra.items()]


X0 = (0.3, -0.2, 0.1)
PLANT = ("plant", "ThirdOrderPlant", [("u", "input"), ("d", "input"), ("x1", "output"), ("x2", "output"),
                                      ("x3", "output")],
         [("x1_0", "Real", X0[0]), ("x2_0", "Real", X0[1]), ("x3_0", "Real", X0[2])])
CURRENT = ("current", "OceanCurrent", [("d_y", "output")], [("profile_y", "String", "slow")])
BENCH_WIRES = [("plant", "x1", "controller", "x1"), ("plant", "x2", "controller", "x2"),
               ("plant", "x3", "controller", "x3"), ("current", "d_y", "plant", "d"),
               ("controller", "u", "plant", "u")]


def benchmark_ssp(path, fmu_dir, start=0.0, stop=0.2, step=1e-3, controller_extra=None, wires=None,
                  plant=PLANT):
    controller = ("controller", "UdeSmc", [("x1", "input"), ("x2", "input"), ("x3", "input"), ("u", "output")],
                  controller_parameters(A_CHAIN, B_CHAIN, S_BENCH, **(controller_extra or {})))
    text = ssd([plant, CURRENT, controller], wires or BENCH_WIRES, start, stop, step)
    return write_ssp(path, text, ["ThirdOrderPlant", "OceanCurrent", "UdeSmc"], fmu_dir)


def max_difference(a, b):
    shared = [n for n in a.dtype.names if n in b.dtype.names and n != "time"]
    assert len(shared) >= 4
    assert np.array_equal(a["time"], b["time"])
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in shared)


# -- co-simulation equals the monolithic simulation ------------------------------------------------
@pytest.mark.parametrize("name", BENCHMARK_SYSTEMS + AUV_SYSTEMS)
def test_cosimulation_equals_monolithic(fmu_dir, name):
    stop = 0.5 if name.startswith("benchmark") else 2.0
    cosim = simulate(name, stop_time=stop, fmus_dir=fmu_dir)
    reference = simulate_monolithic(name, stop_time=stop, fmus_dir=fmu_dir)
    assert set(cosim.dtype.names) == set(reference.dtype.names)
    assert max_difference(cosim, reference) <= 1e-9


@pytest.mark.parametrize("name", ["auv-fast2-mixed", "benchmark-fast-sta"])
def test_jacobi_equals_monolithic_jacobi(fmu_dir, name):
    stop = 0.5 if name.startswith("benchmark") else 2.0
    cosim = simulate(name, stop_time=stop, coupling="jacobi", fmus_dir=fmu_dir)
    assert max_difference(cosim, simulate_monolithic(name, stop_time=stop, coupling="jacobi",
                                                     fmus_dir=fmu_dir)) <= 1e-9
    # Jacobi feeds the controllers the plant one step late, so it is a different discrete loop
    gauss_seidel = simulate(name, stop_time=stop, fmus_dir=fmu_dir)
    assert max_difference(cosim, gauss_seidel) > 1e-6


def test_jacobi_delay_is_first_order_on_the_benchmark(fmu_dir):
    """Jacobi and Gauss-Seidel differ by a one-step delay of u: the state gap shrinks like h."""
    gaps = []
    for h in (1e-3, 5e-4):
        jacobi = simulate("benchmark-slow-ude", stop_time=1.0, step=h, coupling="jacobi", fmus_dir=fmu_dir)
        gauss_seidel = simulate("benchmark-slow-ude", stop_time=1.0, step=h, fmus_dir=fmu_dir)
        gaps.append(max(float(np.max(np.abs(jacobi[f"plant.x{i}"] - gauss_seidel[f"plant.x{i}"]))) for i in (1, 2, 3)))
    assert 1.8 < gaps[0] / gaps[1] < 2.2 and gaps[1] < 0.05, gaps


# -- convergence to the continuous closed loop ------------------------------------------------------
def declared(structure, component):
    """Parameter values of a component: the FMU's start values overridden by the system's bindings."""
    with zipfile.ZipFile(structure.path) as archive:
        _, values, _ = model_description_defaults(archive, structure.component(component).source)
    values.update({p.name: p.value for p in structure.component(component).parameters})
    return values


def profile(structure, plane):
    parameters = declared(structure, "current")
    bias, amplitude, omega, phase = PROFILES[parameters[f"profile_{plane}"]]
    return lambda t: bias + amplitude * math.sin(omega * t + phase)


def controller_model(structure, name):
    p = declared(structure, name)
    a = np.array([[p[f"A{i}{j}"] for j in (1, 2, 3)] for i in (1, 2, 3)])
    return a, np.array([p[f"B{i}"] for i in (1, 2, 3)]), np.array([p[f"S{i}"] for i in (1, 2, 3)]), p


def ude_control(a, b, s, p, x, x_r, dx_r, integral):
    """u = u_eq + u_n of eqs. (16), (26)."""
    sb = s @ b
    sigma = s @ (x - x_r)
    u_eq = -(s @ a @ x + p["K"] * sigma - s @ dx_r) / sb
    return u_eq - (sigma + p["K2"] * integral) / (sb * p["tau"]), sigma


def benchmark_ode(structure, t_end):
    """Eq. (32) + UDE (26) as one ODE: x' = A x + B (u + d), I' = sigma."""
    a, b, s, p = controller_model(structure, "controller")
    d = profile(structure, "y")
    x0 = np.array([declared(structure, "plant")[f"x{i}_0"] for i in (1, 2, 3)])
    zero = np.zeros(3)

    def rhs(t, z):
        x, integral = z[:3], z[3]
        u, sigma = ude_control(a, b, s, p, x, zero, zero, integral)
        return np.concatenate([np.array(A_CHAIN) @ x + np.array(B_CHAIN) * (u + d(t)), [sigma]])

    return solve_ivp(rhs, (0.0, t_end), np.concatenate([x0, [0.0]]), method="DOP853", rtol=1e-11, atol=1e-12,
                     dense_output=True), (("plant.x1", 0), ("plant.x2", 1), ("plant.x3", 2))


def auv_plane_matrices(plane, p_uncertainty, u0, depth_sign):
    """(A, b) of one linearised plane from the NPS AUV II data (design notes, eqs. 2-5), coefficients x (1 + p)."""
    rho, length = nps_auv2.RHO, nps_auv2.LENGTH

    def dim(name, table):
        k, j = nps_auv2.SCALING[name]
        return table[name] * (1.0 + p_uncertainty) * 0.5 * rho * length ** k * u0 ** j

    if plane == "y":
        c = {n: dim(n, nps_auv2.STEERING) for n in nps_auv2.STEERING}
        m = nps_auv2.MASS
        mass = np.array([[m - c["Yv_dot"], -c["Yr_dot"]], [-c["Nv_dot"], nps_auv2.IZ - c["Nr_dot"]]])
        top = np.linalg.solve(mass, np.array([[c["Yv"], c["Yr"] - m * u0], [c["Nv"], c["Nr"]]]))
        b2 = np.linalg.solve(mass, np.array([c["Y_dr"], c["N_dr"]]))
        return np.array([[top[0, 0], top[0, 1], 0.0], [top[1, 0], top[1, 1], 0.0], [0.0, 1.0, 0.0]]), \
            np.array([b2[0], b2[1], 0.0])
    c = {n: dim(n, nps_auv2.DIVING) for n in nps_auv2.DIVING}
    inertia = nps_auv2.IY - c["Mq_dot"]
    return np.array([[c["Mq"] / inertia, -nps_auv2.ZG * nps_auv2.WEIGHT / inertia, 0.0], [1.0, 0.0, 0.0],
                     [0.0, depth_sign * u0, 0.0]]), np.array([c["M_ds"] / inertia, 0.0, 0.0])


def signal(mode, offset, amplitude, start_time, period, tau, omega, phase):
    """y(t), y', y'', y''' of the reference signals: constant, sine, or steps through 1/(tau s + 1)^3."""
    def at(t):
        if mode == "constant":
            return np.array([offset, 0.0, 0.0, 0.0])
        if mode == "sine":
            w, arg = omega, omega * t + phase
            return np.array([offset + amplitude * math.sin(arg), amplitude * w * math.cos(arg),
                             -amplitude * w * w * math.sin(arg), -amplitude * w ** 3 * math.cos(arg)])
        y = np.array([offset, 0.0, 0.0, 0.0])
        k, a = 0, 1.0 / tau
        while t >= start_time + k * period and (k == 0 or period > 0):
            s = t - start_time - k * period
            e = math.exp(-a * s)
            sign = 1.0 if k % 2 == 0 else -1.0
            y += sign * amplitude * np.array([1 - e * (1 + a * s + (a * s) ** 2 / 2), a * e * (a * s) ** 2 / 2,
                                              a ** 3 * e * (s - a * s * s / 2),
                                              a ** 3 * e * (1 - 2 * a * s + (a * s) ** 2 / 2)])
            k += 1
        return y
    return at


def auv_ode(structure, t_end):
    """Both planes + two UDE controllers (26) as one ODE of 8 states, reference and current given in time."""
    plant = declared(structure, "plant")
    assert plant["uncertainty_seed"] == 0 and not plant["fin_saturation"] and plant["depth_sign"] == 1
    assert all(plant[f"{x}_0"] == 0.0 for x in ("v", "r", "psi", "q", "theta", "z"))
    u0, depth_sign = plant["u0"], plant["depth_sign"]
    reference = declared(structure, "reference")
    assert reference["u0"] == u0 and reference["depth_sign"] == depth_sign
    keys = ("mode", "offset", "amplitude", "start_time", "period", "tau", "omega", "phase")
    heading = signal(*(reference[f"heading_{k}"] for k in keys))
    depth = signal(*(reference[f"depth_{k}"] for k in keys))
    c = u0 * depth_sign
    planes = []
    for plane, name in (("y", "steering"), ("z", "diving")):
        a_p, b_p = auv_plane_matrices(plane, plant["uncertainty"], u0, depth_sign)
        a, b, s, p = controller_model(structure, name)
        planes.append((a_p, b_p, a, b, s, p, profile(structure, plane)))

    # sway reference: the nominal steering rows with the rudder eliminated, v' = p v + q1 r + q2 r',
    # in steady state under the sine heading, v_r = alpha sin(w t + phase) + beta cos(w t + phase)
    assert reference["heading_mode"] == "sine"
    a_y, b_y = planes[0][2], planes[0][3]
    p_sway = a_y[0, 0] - b_y[0] * a_y[1, 0] / b_y[1]
    q1, q2 = a_y[0, 1] - b_y[0] * a_y[1, 1] / b_y[1], b_y[0] / b_y[1]
    w, amplitude, phase = reference["heading_omega"], reference["heading_amplitude"], reference["heading_phase"]
    alpha, beta = np.linalg.solve([[p_sway, w], [-w, p_sway]], [q2 * amplitude * w * w, -q1 * amplitude * w])

    def references(t):
        psi = heading(t)
        z = depth(t)
        angle = w * t + phase
        v_r = alpha * math.sin(angle) + beta * math.cos(angle)
        dv_r = w * (alpha * math.cos(angle) - beta * math.sin(angle))
        return ((np.array([v_r, psi[1], psi[0]]), np.array([dv_r, psi[2], psi[1]])),
                (np.array([z[2] / c, z[1] / c, z[0]]), np.array([z[3] / c, z[2] / c, z[1]])))

    def rhs(t, state):
        out = []
        for k, ((a_p, b_p, a, b, s, p, d), (x_r, dx_r)) in enumerate(zip(planes, references(t))):
            x, integral = state[4 * k:4 * k + 3], state[4 * k + 3]
            u, sigma = ude_control(a, b, s, p, x, x_r, dx_r, integral)
            out += list(a_p @ x + b_p * u + b * d(t)) + [sigma]
        return out

    return solve_ivp(rhs, (0.0, t_end), np.zeros(8), method="DOP853", rtol=1e-11, atol=1e-13,
                     dense_output=True), (("plant.v", 0), ("plant.r", 1), ("plant.psi", 2), ("plant.q", 4),
                                          ("plant.theta", 5), ("plant.z", 6))


# tolerance on the max state error at h = 5e-4: the sampled loop (u and d held, UDE integral by
# explicit Euler) is first order; measured 0.016 (benchmark, |x3| up to 4.5) and 3.1e-5 (AUV)
@pytest.mark.parametrize("name, horizon, ode, tolerance", [
    ("benchmark-fast-ude", 2.0, benchmark_ode, 0.025),
    ("auv-slow-ude", 4.0, auv_ode, 5e-5),
])
def test_ude_systems_converge_to_the_continuous_loop_first_order(fmu_dir, name, horizon, ode, tolerance):
    structure = read_ssp(fmu_dir / f"{name}.ssp")
    solution, states = ode(structure, horizon)
    errors = []
    for h in (4e-3, 2e-3, 1e-3, 5e-4):
        result = simulate(name, stop_time=horizon, step=h, fmus_dir=fmu_dir)
        exact = solution.sol(result["time"])
        errors.append(max(float(np.max(np.abs(result[column] - exact[i]))) for column, i in states))
    ratios = [errors[k] / errors[k + 1] for k in range(len(errors) - 1)]
    assert all(1.7 < r < 2.3 for r in ratios), (errors, ratios)  # first order: halving h halves the error
    assert errors[-1] < tolerance, errors


# -- time grid and initial row ------------------------------------------------------------------
def test_rows_are_labelled_with_the_time_their_values_belong_to(fmu_dir, tmp_path):
    start, step = 0.5, 1e-3
    path = benchmark_ssp(tmp_path / "grid.ssp", fmu_dir, start=start, stop=3.0, step=step)
    result = simulate(path)
    n = np.arange(len(result))
    assert len(result) == 2501
    assert all(result["time"][k] == start + k * step for k in n)
    # the current's output in row n is d(t_n) = sin(0.2 t_n) (eq. 49), not d(t_n+1) nor d(t_n-1)
    assert np.max(np.abs(result["current.d_y"] - np.sin(0.2 * (start + n * step)))) < 1e-12
    # plant row 0 is x0 (bound parameters), the controller's u is the law (16) + (26) at x0
    row = result[0]
    assert (row["plant.x1"], row["plant.x2"], row["plant.x3"]) == X0
    x = np.array(X0)
    sigma = np.dot(S_BENCH, x)
    sb = np.dot(S_BENCH, B_CHAIN)
    u_expected = -(np.dot(S_BENCH, np.array(A_CHAIN) @ x) + 5.0 * sigma) / sb - sigma / (sb * 0.1)
    assert row["controller.sigma"] == pytest.approx(sigma, abs=1e-15)
    assert row["controller.u"] == pytest.approx(u_expected, rel=1e-14)
    # row 1 is the exact ZOH step of eq. (32) with u0 and d(t0) held
    m = np.zeros((5, 5))
    m[:3, :3], m[:3, 3], m[:3, 4] = A_CHAIN, B_CHAIN, B_CHAIN
    x1 = (expm(m * step) @ np.concatenate([x, [u_expected, math.sin(0.2 * start)]]))[:3]
    assert np.allclose([result[1][f"plant.x{i}"] for i in (1, 2, 3)], x1, rtol=0, atol=1e-12)


def test_stop_and_step_overrides_and_output_subset(fmu_dir, tmp_path):
    path = benchmark_ssp(tmp_path / "subset.ssp", fmu_dir)
    result = simulate(path, stop_time=0.05, step=1e-2, outputs=["controller.u", "plant.x1"])
    assert result.dtype.names == ("time", "controller.u", "plant.x1")
    assert np.array_equal(result["time"], np.arange(6) * 1e-2)
    full = simulate(path, stop_time=0.05, step=1e-2)
    assert np.array_equal(full["controller.u"], result["controller.u"])


# -- a third-party FMU with an .ssv parameter set and linear transformations -------------------------
THIRD_PARTY_SLAVE = '''
import math
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class ScalarLagPlant(Fmi2Slave):
    """x' = a x + direction * b * w, w held over the step, integrated exactly; frozen holds x."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a, self.b, self.x_start, self.direction, self.frozen, self.label = -0.5, 2.0, 0.0, 1, False, ""
        self.w, self.x = 0.0, 0.0
        for name in ("a", "b", "x_start"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        self.register_variable(Integer("direction", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Boolean("frozen", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(String("label", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed))
        self.register_variable(Real("w", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x_start

    def do_step(self, current_time, step_size):
        if not self.frozen:
            phi = math.exp(self.a * step_size)
            self.x = phi * self.x + (phi - 1.0) / self.a * self.direction * self.b * self.w
        return True
'''


def build_plain_pythonfmu(folder, module, source, name):
    """folder/<name>.fmu built by pythonfmu alone (its own binary) from the slave source, as module <module>."""
    from pythonfmu import FmuBuilder

    script = folder / f"{module}.py"
    script.write_text(textwrap.dedent(source))
    return Path(FmuBuilder.build_FMU(script, dest=folder / f"{name}.fmu", needsExecutionTool=False))


@pytest.fixture(scope="module")
def third_party_fmu(tmp_path_factory):
    """A pythonfmu FMU the project's build knows nothing about (own module name)."""
    return build_plain_pythonfmu(tmp_path_factory.mktemp("third_party"), "thirdparty_scalar_lag_plant",
                                 THIRD_PARTY_SLAVE, "ScalarLagPlant")


def test_third_party_fmu_with_ssv_and_linear_transformations(fmu_dir, tmp_path, third_party_fmu):
    a, b, x_start, direction = -0.5, 1.5, 2.0, -1
    gain, bias = 4.0, -0.25  # sensor: controller sees y = gain x + bias
    drive, trim = 0.5, 0.1  # actuator: plant sees w = drive u + trim
    h, steps, k = 1e-2, 800, 3.0
    ssv = ('<?xml version="1.0" encoding="UTF-8"?>'
           + parameter_set([("a", "Real", a), ("b", "Real", b), ("x_start", "Real", x_start),
                            ("direction", "Integer", direction), ("frozen", "Boolean", "false"),
                            ("label", "String", "lag")]).replace(
               "<ssv:ParameterSet ", '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                                     'SystemStructureParameterValues" ', 1))
    # controller on the scalar plant y' = a y + (gain direction b drive) u + ...: only x1 is used
    b_model = gain * direction * b * drive
    controller = ("controller", "SignDoSmc", [("x1", "input"), ("u", "output")],
                  controller_parameters(((a, 0, 0), (0, 0, 0), (0, 0, 0)), (b_model, 0, 0), (1.0, 0, 0),
                                        K=k, K1=0.0))
    plant = ("plant", "ScalarLagPlant", [("w", "input"), ("x", "output")], "resources/plant.ssv")
    text = ssd([plant, controller], [("plant", "x", "controller", "x1", (gain, bias)),
                                     ("controller", "u", "plant", "w", (drive, trim))], 0.0, steps * h, h)
    with zipfile.ZipFile(tmp_path / "third.ssp", "w") as archive:
        archive.writestr("SystemStructure.ssd", text)
        archive.write(third_party_fmu, "resources/ScalarLagPlant.fmu")
        archive.write(fmu_dir / "SignDoSmc.fmu", "resources/SignDoSmc.fmu")
        archive.writestr("resources/plant.ssv", ssv)
    result = simulate(tmp_path / "third.ssp")
    # closed form: u_n = -(a y_n + k y_n) / b_model with y_n = gain x_n + bias (eq. 16, sigma = y, K1 = 0);
    # x_n+1 = phi x_n + gamma (drive u_n + trim): x_n = x* + (x_0 - x*) lam^n
    phi = math.exp(a * h)
    gamma = (phi - 1.0) / a * direction * b
    c = -(a + k) / b_model
    lam = phi + gamma * drive * c * gain
    constant = gamma * (drive * c * bias + trim)
    x_fixed = constant / (1.0 - lam)
    n = np.arange(steps + 1)
    x_closed = x_fixed + (x_start - x_fixed) * lam ** n
    assert np.max(np.abs(result["plant.x"] - x_closed)) < 1e-12
    assert np.max(np.abs(result["controller.u"] - c * (gain * x_closed + bias))) < 1e-10
    assert abs(lam) < 1.0 and abs(result["plant.x"][-1] - x_fixed) < 1e-6


# -- errors -----------------------------------------------------------------------------------------
def corrupt(tmp_path, fmu_dir, replace=None, name="bad.ssp", **kwargs):
    path = benchmark_ssp(tmp_path / "ok.ssp", fmu_dir, **kwargs)
    if replace is None:
        return path
    with zipfile.ZipFile(path) as archive:
        text = archive.read("SystemStructure.ssd").decode()
    assert replace[0] in text
    return write_ssp(tmp_path / name, text.replace(*replace), ["ThirdOrderPlant", "OceanCurrent", "UdeSmc"], fmu_dir)


CURRENT_CONNECTOR = '<ssd:Connector name="d_y" kind="output"><ssc:Real/></ssd:Connector>'
ERRORS = [
    ("missing file", lambda p, f: p / "nowhere.ssp", {}, "nowhere.ssp: no such file"),
    ("not a zip", lambda p, f: (p / "text.ssp").write_text("hello") and p / "text.ssp", {}, "not a ZIP file"),
    ("no ssd", lambda p, f: zipfile.ZipFile(p / "empty.ssp", "w").close() or p / "empty.ssp", {},
     "no SystemStructure.ssd"),
    ("unknown component", lambda p, f: corrupt(p, f, ('startElement="current"', 'startElement="ocean"')), {},
     "unknown component 'ocean'"),
    ("unknown connector", lambda p, f: corrupt(p, f, ('startConnector="d_y"', 'startConnector="d_q"')), {},
     "component 'current' has no connector 'd_q'"),
    ("connector not in FMU", lambda p, f: corrupt(p, f, ('"d_y"', '"flow"')), {},
     "component 'current' (OceanCurrent.fmu): connector 'flow' is not a variable of the FMU"),
    ("unknown parameter", lambda p, f: corrupt(p, f, ('name="x1_0"', 'name="x9_0"')), {},
     "'x9_0' is not a variable of the FMU"),
    ("wrong type", lambda p, f: corrupt(p, f, ('<ssv:String value="slow"/>', '<ssv:Integer value="3"/>')), {},
     "parameter 'profile_y' is String in the FMU but bound as Integer"),
    ("bad number", lambda p, f: corrupt(p, f, ('<ssv:Real value="0.3"/>', '<ssv:Real value="lots"/>')), {},
     "parameter 'x1_0' = 'lots' is not a number"),
    # one XML-Schema-typed parse for every value, inline in the SSD as in an SSV: Python's float() and int() take
    # these, an xs:double or xs:int does not; an Integer beyond 32 bits would wrap in the FMU (4294967303 -> 7)
    ("number with an underscore", lambda p, f: corrupt(p, f, ('<ssv:Real value="0.3"/>', '<ssv:Real value="1_000"/>')),
     {}, "parameter 'x1_0' = '1_000' is not a number"),
    ("full-width digits", lambda p, f: corrupt(p, f, ('<ssv:Real value="0.3"/>', '<ssv:Real value="\uff11\uff10"/>')),
     {}, "parameter 'x1_0' = '\uff11\uff10' is not a number"),
    ("integer beyond 32 bits", lambda p, f: corrupt(p, f, ('<ssv:Real value="0.3"/>',
                                                           '<ssv:Integer value="4294967303"/>')),
     {}, "parameter 'x1_0' = '4294967303' does not fit an Integer of 32 bits (-2147483648 to 2147483647)"),
    ("nan start time", lambda p, f: corrupt(p, f, ('startTime="0.0"', 'startTime="NaN"')), {},
     "startTime = 'NaN' is not a finite number"),
    ("infinite factor", lambda p, f: corrupt(p, f, ('endConnector="d">', 'endConnector="d"><ssc:LinearTransformation '
                                                                          'factor="INF" offset="0"/>')), {},
     "factor = 'INF' is not a finite number"),
    ("connector kind not the FMU's", lambda p, f: corrupt(p, f, (CURRENT_CONNECTOR, CURRENT_CONNECTOR +
                                                                 '<ssd:Connector name="omega_y" kind="input">'
                                                                 '<ssc:Real/></ssd:Connector>')), {},
     "component 'current' (OceanCurrent.fmu): connector 'omega_y' is declared input but the FMU's variable has "
     "causality parameter"),
    ("connector type not the FMU's", lambda p, f: corrupt(p, f, (CURRENT_CONNECTOR, CURRENT_CONNECTOR +
                                                                 '<ssd:Connector name="profile_y" kind="parameter">'
                                                                 '<ssc:Real/></ssd:Connector>')), {},
     "connector 'profile_y' is declared Real but the FMU's variable is String"),
    ("inout connector", lambda p, f: corrupt(p, f, (CURRENT_CONNECTOR, CURRENT_CONNECTOR +
                                                    '<ssd:Connector name="d_z" kind="inout"><ssc:Real/>'
                                                    '</ssd:Connector>')), {},
     "connector 'd_z' has kind 'inout'; supported: input, output, parameter, calculatedParameter"),
    ("binding to an input", lambda p, f: corrupt(p, f, ('name="x1_0"', 'name="u"')), {},
     "component 'plant' (ThirdOrderPlant.fmu): input 'u' is bound (component 'plant' inline parameter set) but "
     "fed by controller.u, which sets it before every step: the bound start value would never act"),
    ("too many steps", lambda p, f: corrupt(p, f), {"stop_time": 1e7, "step": 1e-4},
     "give 1e+11 steps, more than the 1e+09 the master runs"),
    ("more rows than memory", lambda p, f: corrupt(p, f), {"stop_time": 1e5, "step": 1e-4},
     "1000000001 rows of 15 columns need 111.8 GiB, more than the"),  # time, 4 plant, 5 current, 5 controller
    ("step not dividing the run", lambda p, f: corrupt(p, f), {"stop_time": 0.25, "step": 0.1},
     "communication step 0.1 s does not divide the time from 0.0 s to the stop time 0.25 s (2.5 steps)"),
    ("zero step", lambda p, f: corrupt(p, f), {"step": 0.0}, "communication step 0.0 must be a positive"),
    ("negative step", lambda p, f: corrupt(p, f), {"step": -1e-3}, "communication step -0.001 must be a positive"),
    ("nan step", lambda p, f: corrupt(p, f), {"step": math.nan}, "communication step nan must be a positive"),
    ("stop before start", lambda p, f: corrupt(p, f), {"stop_time": -1.0}, "stop time -1.0 is before the start"),
    ("unknown system", lambda p, f: "benchmark-medium-ude", {}, "unknown system 'benchmark-medium-ude'; known"),
    ("unknown coupling", lambda p, f: corrupt(p, f), {"coupling": "newton"}, "coupling 'newton' is not one of"),
    ("unknown output", lambda p, f: corrupt(p, f), {"outputs": ["plant.y"]}, "'plant' has no Real output 'y'"),
]


@pytest.mark.parametrize("label, make, options, message", ERRORS, ids=[e[0] for e in ERRORS])
def test_bad_input_gives_a_clear_error(fmu_dir, tmp_path, label, make, options, message):
    system = make(tmp_path, fmu_dir)
    with pytest.raises((SspError, CosimError)) as error:
        simulate(system, fmus_dir=fmu_dir, **options)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_unknown_system_lists_the_known_ones(fmu_dir):
    with pytest.raises(SspError) as error:
        simulate("nope", fmus_dir=fmu_dir)
    assert "benchmark-fast-sta" in str(error.value) and "auv-fast2-mixed" in str(error.value)


def test_fmu_error_names_component_time_and_logged_message(fmu_dir, tmp_path):
    # a bad parameter: the controller refuses K = -1 in exitInitializationMode
    path = benchmark_ssp(tmp_path / "gain.ssp", fmu_dir, controller_extra={"K": -1.0})
    with pytest.raises(CosimError) as error:
        simulate(path)
    text = str(error.value)
    assert "component 'controller' (UdeSmc.fmu): fmi2ExitInitializationMode failed with fmi2Error at t = 0.0" in text
    assert "K = -1.0 must be positive" in text
    # a bad input during the run: u scaled to infinity reaches the plant in the first step
    wires = BENCH_WIRES[:4] + [("controller", "u", "plant", "u", (1e308, 0.0))]
    path = benchmark_ssp(tmp_path / "inf.ssp", fmu_dir, start=0.25, stop=0.5, wires=wires)
    with pytest.raises(CosimError) as error:
        simulate(path)
    text = str(error.value)
    assert "component 'plant' (ThirdOrderPlant.fmu): fmi2DoStep failed with fmi2Error at t = 0.25" in text
    assert "inputs must be finite" in text and "\n" not in text


def test_cli_run_writes_csv_and_plot_and_reports_errors_in_one_line(fmu_dir, tmp_path, capsys):
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    code = cli.main(["run", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--stop-time", "0.2", "--out", str(out),
                     "--plot", str(png)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "2000 steps" in captured.out and str(out) in captured.out
    table = read_csv(out)
    assert table.dtype.names[0] == "time" and "controller.sigma" in table.dtype.names
    reference = simulate("benchmark-fast-sta", stop_time=0.2, fmus_dir=fmu_dir)
    assert all(np.array_equal(table[n], reference[n]) for n in reference.dtype.names)  # %.17g round-trips
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    code = cli.main(["run", "benchmark-fast-sta", "--fmus", str(fmu_dir), "--stop-time", "1e6", "--step", "1e-4"])
    captured = capsys.readouterr()
    assert code == 2 and captured.err.count("\n") == 1
    assert captured.err.startswith("auv-cosim run: stop time 1000000.0 s and communication step 0.0001 s give 1e+10 "
                                   "steps, more than the 1e+09")


# -- full horizons ---------------------------------------------------------------------------------
# On the native FMUs, which give the pythonfmu FMUs' numbers bit for bit (tests/test_native_crosscheck.py): these
# are properties of the systems over their whole horizon, not of pythonfmu.
def test_benchmark_sta_full_horizon_rejects_the_fast_disturbance(native_fmu_dir):
    result = simulate("benchmark-fast-sta", fmus_dir=native_fmu_dir, outputs=["plant.x1", "plant.x2", "plant.x3"])
    assert result["time"][-1] == 40.0 and len(result) == 400_001
    last_quarter = result[result["time"] >= 30.0]
    worst = max(float(np.max(np.abs(last_quarter[f"plant.x{i}"]))) for i in (1, 2, 3))
    assert worst < 1e-3  # section 3.2.4: STA converges under 5 sin(1.2 t) (design notes: 6.1e-5)


def test_auv_full_horizon_tracks_and_equals_monolithic(fmu_dir, native_fmu_dir):
    name = "auv-fast2-sta"
    result = simulate(name, fmus_dir=native_fmu_dir)
    assert result["time"][-1] == 100.0 and all(np.all(np.isfinite(result[n])) for n in result.dtype.names)
    settled = result[result["time"] >= 20.0]
    heading_error = np.max(np.abs(settled["plant.psi"] - settled["reference.psi_r"]))
    depth_error = np.max(np.abs(settled["plant.z"] - settled["reference.z_r"]))
    # bounded tracking under the fast current (51) with 20 % uncertainty: heading within a fifth of the
    # 0.5 rad sine amplitude, depth within 5 cm of the 2 m steps (measured: 0.054 rad, 1.7e-4 m)
    assert heading_error < 0.1 and depth_error < 0.05, (heading_error, depth_error)
    assert max_difference(result, simulate_monolithic(name, fmus_dir=fmu_dir)) <= 1e-9


def test_python_loop_equals_c_loop(fmu_dir, tmp_path, monkeypatch):
    """Without a C compiler the master steps in Python: same operations, same numbers, same errors."""
    import auv_cosim.master.stepping

    assert auv_cosim.master.stepping._loop_library() is not None  # gcc is required by the FMU build, so the C loop is used here
    couplings = ("gauss-seidel", "jacobi")
    compiled = {c: simulate("auv-fast2-mixed", stop_time=0.5, coupling=c, fmus_dir=fmu_dir) for c in couplings}
    monkeypatch.setattr(auv_cosim.master.stepping, "_LOOP", None)
    assert auv_cosim.master.stepping._loop_library() is None
    for coupling in couplings:
        python = simulate("auv-fast2-mixed", stop_time=0.5, coupling=coupling, fmus_dir=fmu_dir)
        assert all(np.array_equal(python[n], compiled[coupling][n]) for n in python.dtype.names)
    wires = BENCH_WIRES[:4] + [("controller", "u", "plant", "u", (1e308, 0.0))]
    with pytest.raises(CosimError, match=r"component 'plant' \(ThirdOrderPlant.fmu\): fmi2DoStep failed with "
                                         r"fmi2Error at t = 0.0: .*inputs must be finite"):
        simulate(benchmark_ssp(tmp_path / "inf.ssp", fmu_dir, wires=wires))
