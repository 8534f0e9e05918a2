"""The report's figures (matplotlib, Agg backend): the paper's Figs. 4-9 and 11-16, the step-size effect, a summary."""
import math

import numpy as np

from auv_cosim.study import metrics
from auv_cosim.study.report.judge import CONVERGED, PRECISE
from auv_cosim.study.report.plan import (AUV_CURRENT_TEXTS, BENCHMARK_DISTURBANCES, PAPER_AUV_CURRENTS,
                                         PAPER_BENCHMARK_CURRENTS, PAPER_CONTROLLERS, label, reference_amplitudes)
from auv_cosim.study.run_metrics import PLANES

COLOURS = {"signdo": "tab:red", "ude": "tab:blue", "sta": "tab:green"}
PLANE_TEXT = {"diving": ("depth z [m] (up)", "pitch rate q [rad/s]", "stern plane delta_s [rad]"),
              "steering": ("heading psi [rad]", "yaw rate r [rad/s]", "rudder delta_r [rad]")}
PAPER_BENCHMARK_FIGURES = {"slow": "4-6", "fast": "7-9"}  # section 3.2.4
PAPER_FIGURES = {("slow", "diving"): 11, ("slow", "steering"): 12, ("fast1", "diving"): 13,
                 ("fast1", "steering"): 14, ("fast2", "diving"): 15, ("fast2", "steering"): 16}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, figure, path):
    """Lay out, write as PNG and close a figure; returns its path."""
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def _line(ax, traces, name, controller, **style):
    ax.plot(traces["time"], traces[name], color=COLOURS.get(controller), linewidth=0.7,
            label=label(controller), **style)


def _worst_state(traces):
    """max_i |x_i| at each sample, floored at 1e-12 for a log axis."""
    return np.maximum(np.max(np.abs([traces[f"plant.x{i}"] for i in (1, 2, 3)]), axis=0), 1e-12)


def figure_benchmark(results, scenario, path):
    """The states, max_i |x_i| and u of the paper's controllers under one benchmark disturbance."""
    plt = _pyplot()
    figure, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    for controller in PAPER_CONTROLLERS:
        traces = results.outcomes[results.run("benchmark", scenario, controller)]["traces"]
        if traces is None:
            continue
        for i in range(3):
            _line(axes[i], traces, f"plant.x{i + 1}", controller)
        axes[3].semilogy(traces["time"], _worst_state(traces), color=COLOURS[controller], linewidth=0.7,
                         label=label(controller))
        _line(axes[4], traces, "controller.u", controller, alpha=0.8)
    axes[3].axhline(CONVERGED, color="k", linestyle=":", linewidth=0.8, label=f"{CONVERGED:g}")
    for ax, text in zip(axes, ("(a) x1", "(a) x2", "(a) x3", "max_i |x_i| (log)", "(b) control u")):
        ax.set_ylabel(text)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[3].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    h = results.mode.benchmark_step
    figure.suptitle(f"Benchmark (32), d = {BENCHMARK_DISTURBANCES[scenario]}: paper Figs. "
                    f"{PAPER_BENCHMARK_FIGURES[scenario]}, h = {h:g} s, default readings")
    return _save(plt, figure, path)


def figure_benchmark_domains(results, path):
    """STA on the benchmark fast disturbance with its gains in the sigma vs the input (= printed) domain."""
    plt = _pyplot()
    figure, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    styles = {"default": ("tab:green", "STA, sigma domain (default)"), "sta-input": ("tab:olive", "STA, input domain")}
    for reading, (colour, text) in styles.items():
        run = results.run("benchmark", "fast", "sta", reading)
        if not results.has(run) or results.outcomes[run]["traces"] is None:
            continue
        traces = results.outcomes[run]["traces"]
        axes[0].semilogy(traces["time"], _worst_state(traces), color=colour, linewidth=0.8, label=text)
        axes[1].plot(traces["time"], traces["controller.u"], color=colour, linewidth=0.7, label=text)
    axes[0].axhline(CONVERGED, color="k", linestyle=":", linewidth=0.8)
    axes[0].set_ylabel("max_i |x_i|")
    axes[1].set_ylabel("u")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    figure.suptitle(f"Benchmark, d = {BENCHMARK_DISTURBANCES['fast']}: STA gain domain (S B = 0.2 > 0, so input = "
                    f"printed)")
    return _save(plt, figure, path)


def auv_title(results, scenario, plane):
    """The AUV figure's title; the paper's figure number only for a (current, plane) the paper shows."""
    figure = PAPER_FIGURES.get((scenario, plane))
    paper = f": paper Fig. {figure};" if figure is not None else ";"
    return (f"AUV {plane}, {AUV_CURRENT_TEXTS[scenario]}, 20 % uncertainty{paper} h = {results.mode.auv_step:g} s, "
            f"default readings (dotted: fin limit)")


def figure_auv(results, scenario, plane, path):
    """Output, rate, u, sigma, e and e_hat of one plane under one current, for each paper controller."""
    plt = _pyplot()
    component, output, reference, rate, lumped = PLANES[plane]
    figure, axes = plt.subplots(5, 1, figsize=(8, 12), sharex=True)
    reference_drawn = False
    for controller in ("sta", "ude", "signdo"):  # STA's chattering band drawn first, under the others
        traces = results.outcomes[results.run("auv", scenario, controller)]["traces"]
        if traces is None:
            continue
        if not reference_drawn:
            axes[0].plot(traces["time"], traces[reference], color="k", linestyle="--", linewidth=1.0, label="reference")
            reference_drawn = True
        _line(axes[0], traces, output, controller)
        _line(axes[1], traces, rate, controller)
        _line(axes[2], traces, f"{component}.u", controller, alpha=0.8)
        _line(axes[3], traces, f"{component}.sigma", controller, alpha=0.8)
        axes[4].plot(traces["time"], traces[f"{component}.e_hat"], color=COLOURS[controller], linewidth=0.6,
                     alpha=0.7, label=f"e_hat {label(controller)}")
        if controller == "sta":
            axes[4].plot(traces["time"], traces[lumped], color="k", linewidth=1.0, label="e (STA run)")
    for limit in (metrics.FIN_LIMIT, -metrics.FIN_LIMIT):
        axes[2].axhline(limit, color="k", linestyle=":", linewidth=0.8)
    texts = PLANE_TEXT[plane] + ("sliding variable sigma", "e and e_hat [rad]")
    for ax, text, letter in zip(axes, texts, "abcde"):
        ax.set_ylabel(f"({letter}) {text}", fontsize="small")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small")
    axes[-1].set_xlabel("time [s]")
    figure.suptitle(auv_title(results, scenario, plane), fontsize="medium")
    return _save(plt, figure, path)


def figure_step_effect(results, path):
    """The control signal over the last second at each step size, and chattering against h."""
    plt = _pyplot()
    scenario, stop, steps = results.mode.step_effect
    figure, axes = plt.subplots(2, 2, figsize=(11, 7))
    for column, controller in enumerate(("sta", "signdo")):
        ax = axes[0][column]
        for h, style in zip(steps, ("-", "--", ":")):
            zoom = results.outcomes[results.run("auv", scenario, controller, step=h, stop_time=stop)]["zoom"]
            if zoom is None:
                continue
            ax.plot(zoom["time"], zoom["diving.u"], style, linewidth=0.8, label=f"h = {h:g} s")
        ax.set_title(f"{label(controller)}, {scenario} diving: stern plane u", fontsize="medium")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    bench_steps = (results.mode.benchmark_step,) + results.mode.benchmark_coarse_steps
    for controller in PAPER_CONTROLLERS:
        values = [results.value(results.run("benchmark", "fast", controller, step=h), "states", "chatter_rms")
                  for h in bench_steps]
        axes[1][0].loglog(bench_steps, values, "o-", color=COLOURS[controller], label=label(controller))
        values = [results.value(results.run("auv", scenario, controller, step=h, stop_time=stop), "diving",
                                "chatter_rms") for h in steps]
        axes[1][1].loglog(steps, values, "o-", color=COLOURS[controller], label=label(controller))
    axes[1][0].set_title(f"benchmark, {BENCHMARK_DISTURBANCES['fast']}: chattering RMS vs h", fontsize="medium")
    axes[1][1].set_title(f"AUV {scenario} diving: chattering RMS vs h ({stop:g} s)", fontsize="medium")
    for ax in axes[1]:
        ax.set_xlabel("communication step h [s]")
        ax.set_ylabel("RMS(u - 50 ms moving average)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    return _save(plt, figure, path)


def _bars(ax, groups, value, title, ylabel):
    """Log-scale bars of value(group, controller) for each paper controller side by side, per group."""
    width = 0.27
    x = np.arange(len(groups))
    for k, controller in enumerate(PAPER_CONTROLLERS):
        heights = [value(group, controller) for group in groups]
        heights = [h if h > 0 and math.isfinite(h) else np.nan for h in heights]
        ax.bar(x + (k - 1) * width, heights, width, color=COLOURS[controller], label=label(controller))
    ax.set_xticks(x)
    ax.set_xticklabels([g[-1] if isinstance(g, tuple) else g for g in groups], fontsize="small")
    ax.set_yscale("log")
    ax.set_title(title, fontsize="medium")
    ax.set_ylabel(ylabel)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize="x-small")


def figure_summary(results, path):
    """Benchmark convergence and chattering, AUV relative tracking error and chattering, default readings."""
    plt = _pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(12, 8))
    bench = list(PAPER_BENCHMARK_CURRENTS)
    _bars(axes[0][0], bench, lambda g, c: results.value(results.run("benchmark", g, c), "states", "last_quarter_max"),
          f"benchmark: max|x| over the last quarter (h = {results.mode.benchmark_step:g} s)", "max |x|")
    axes[0][0].axhline(CONVERGED, color="k", linestyle=":", linewidth=0.8)
    _bars(axes[0][1], bench, lambda g, c: results.value(results.run("benchmark", g, c), "states", "chatter_rms"),
          "benchmark: chattering RMS", "RMS(u - 50 ms average)")
    groups = [(s, p, f"{s}\n{p}") for s in PAPER_AUV_CURRENTS for p in PLANES]
    scales = reference_amplitudes()
    _bars(axes[1][0], groups,
          lambda g, c: results.value(results.run("auv", g[0], c), g[1], "tracking_rms") / scales[g[1]],
          f"AUV: RMS tracking error / reference amplitude (h = {results.mode.auv_step:g} s)", "relative RMS error")
    axes[1][0].axhline(PRECISE, color="k", linestyle=":", linewidth=0.8)
    _bars(axes[1][1], groups, lambda g, c: results.value(results.run("auv", g[0], c), g[1], "chatter_rms"),
          "AUV: chattering RMS of the fin command", "RMS(u - 50 ms average) [rad]")
    figure.suptitle(f"Summary ({results.mode.name} report, default readings; dotted: 1e-3 convergence bound, "
                    f"2 % of the reference amplitude)")
    return _save(plt, figure, path)


def write_figures(results, out):
    """Every figure of the report into out; returns their paths."""
    paths = [figure_benchmark(results, scenario, out / f"benchmark-{scenario}.png")
             for scenario in PAPER_BENCHMARK_CURRENTS]
    paths.append(figure_benchmark_domains(results, out / "benchmark-fast-sta-domains.png"))
    paths += [figure_auv(results, scenario, plane, out / f"auv-{scenario}-{plane}.png")
              for scenario in PAPER_AUV_CURRENTS for plane in PLANES]
    paths.append(figure_step_effect(results, out / "step-effect.png"))
    paths.append(figure_summary(results, out / "summary.png"))
    return paths
