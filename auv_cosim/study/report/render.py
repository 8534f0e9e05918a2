"""The report's text files: report.md, metrics.csv and the README section between the report markers."""
import csv
import os
from pathlib import Path

from auv_cosim.study import metrics
from auv_cosim.study.report.judge import (BETTER, CONVERGED, DETERIORATES, ESTIMATES, NOT_CONVERGED, PRECISE,
                                          SETTLING_SLACK, SMOOTHER, fmt, settings)
from auv_cosim.study.report.plan import (BASELINE_CONTROLLERS, BENCHMARK_DISTURBANCES, PAPER_AUV_CURRENTS, PAPER_BENCHMARK_CURRENTS,
                                         PAPER_CONTROLLERS, READINGS, label, reference_amplitudes)
from auv_cosim.study.run_metrics import AUV_TRANSIENT, PLANES, reference_defaults

README_BEGIN = "<!-- report:begin -->"
README_END = "<!-- report:end -->"

METRIC_COLUMNS = ("last_quarter_max", "tracking_rms", "tracking_iae", "tracking_max", "settling_max",
                  "settling_reference", "u_rms", "u_max", "chatter_rms", "du_sign_changes_per_s",
                  "u_variation_per_s", "over_limit", "time_over_limit", "estimation_rms", "e_rms")
CSV_COLUMNS = ("family", "scenario", "plane", "controller", "reading", "step", "stop_time", "status") + METRIC_COLUMNS


# --- metrics.csv ----------------------------------------------------------------------------------------

def metric_rows(results):
    """One row per run and scope (benchmark: "states"; AUV: each plane), in a stable order; booleans as 0/1,
    metrics a row does not have (or a failed run's) empty."""
    rows = []
    for run, outcome in results.outcomes.items():
        scopes = ["states"] if run.family == "benchmark" else list(PLANES)
        by_scope = {row["scope"]: row for row in outcome["rows"]}
        for scope in scopes:
            row = by_scope.get(scope, {})
            entry = {"family": run.family, "scenario": run.scenario, "plane": scope, "controller": run.controller,
                     "reading": run.reading, "step": run.step, "stop_time": run.stop_time,
                     "status": outcome["status"]}
            for column in METRIC_COLUMNS:
                value = row.get(column, "")
                entry[column] = int(value) if isinstance(value, bool) else value
            rows.append(entry)
    order = {"benchmark": 0, "auv": 1}
    return sorted(rows, key=lambda r: (order[r["family"]], r["scenario"], r["plane"], r["reading"] != "default",
                                       r["reading"], -r["step"], r["controller"], -r["stop_time"]))


def write_csv(rows, path, columns=CSV_COLUMNS):
    """The rows as CSV with the given columns, floats with 6 significant digits."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return path


# --- markdown pieces ------------------------------------------------------------------------------------

def table_md(header, rows):
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def claim_lines(verdicts, systems, count_checks=False):
    """The markdown of a section's claims: a table of [(claim, (evaluated, verdict))] on the systems named (e.g.
    "-fins"), then each claim's settings and checks; count_checks: each setting says how many of its checks pass."""
    rows = [(claim.source, f"\"{claim.quote}\"", claim.rule, f"**{verdict}**") for claim, (_, verdict) in verdicts]
    lines = [table_md(("source", "claim", f"rule on the {systems} systems", "verdict"), rows), ""]
    for claim, (evaluated, verdict) in verdicts:
        lines += [f"#### {claim.identifier}: {verdict}", ""]
        for setting, checks, _, ok in evaluated:
            counted = f" ({sum(c.passed for c in checks)} of {len(checks)} checks)" if count_checks else ""
            lines.append(f"- `{setting.name}` ({setting.text}): {'passes' if ok else 'fails'}{counted}")
            lines += [f"  - {'ok' if c.passed else 'FAIL'}: {c.text()}" for c in checks]
        lines.append("")
    return lines


def cell(results, run, scope, metric):
    """A metric as a table cell: '-' if the run was not simulated, 'diverged' if it failed, yes/no for a flag."""
    if not results.has(run):
        return "-"
    if results.status(run) != "ok":
        return "diverged"
    value = results.value(run, scope, metric)
    if isinstance(value, bool):
        return "yes" if value else "no"
    return fmt(value)


def verdict_table(verdicts, all_settings):
    """Markdown table claim -> verdict and the numbers that decided it, with the settings' legend."""
    rows = []
    for claim, (evaluated, verdict) in verdicts:
        default = evaluated[0][1]
        failing = [c for c in default if not c.passed][:2]
        shown = failing or default[:2]
        numbers = "; ".join(c.text() for c in shown)
        rows.append((f"{claim.source}", f"\"{claim.quote}\"", f"**{verdict}**", numbers))
    legend = ["", "", "Settings: " + "; ".join(f"`{s.name}` = {s.text}" for s in all_settings)
              + ". A * marks a setting simulated for part of the claim's runs (the other checks keep their "
              "default runs). Key numbers: the failing checks under `default` (else the first checks)."]
    return table_md(("claim", "paper (one line)", "verdict", "key numbers (default setting)"), rows) + "\n".join(legend)


def tracking_floor(results, plane, controller):
    """RMS tracking error of the controller with no current and no uncertainty ("nominal" reading)."""
    return results.measured(results.run("auv", "slow", controller, "nominal"), plane, "tracking_rms")


# --- report.md sections ---------------------------------------------------------------------------------

def _settings_section(results, wall, jobs):
    mode = results.mode
    heading, depth = reference_defaults()["heading"], reference_defaults()["depth"]
    lines = [f"# Reproduction report ({mode.name})", "",
             f"Generated by `auv-cosim report{' --quick' if mode.name == 'quick' else ''}`: "
             f"{len(results.outcomes)} co-simulations through auv_cosim.master.run on the .ssp archives, "
             f"{jobs} parallel processes, {wall:.0f} s wall time.", "",
             "## Settings of every number", "",
             f"- Benchmark (eq. 32, section 3.2.4): systems `benchmark-<{'|'.join(PAPER_BENCHMARK_CURRENTS)}>-"
             f"<controller>`, x0 = [1 1 1], horizon {mode.benchmark_stop:g} s, communication step h = "
             f"{mode.benchmark_step:g} s unless a row says otherwise; metrics over the last quarter of the run "
             f"(t >= {0.75 * mode.benchmark_stop:g} s).",
             f"- AUV (section 6): systems `auv-<{'|'.join(PAPER_AUV_CURRENTS)}>-<controller>`, 20 % uncertainty, "
             f"horizon {mode.auv_stop:g} s, h = {mode.auv_step:g} s unless a row says otherwise; metrics over t >= "
             f"{AUV_TRANSIENT:g} s. Reference: heading {heading['amplitude']:g} sin({heading['omega']:g} t) rad, "
             f"depth steps of {depth['amplitude']:g} m (z up) every {depth['period']:g} s from t = "
             f"{depth['start_time']:g} s.",
             f"- Step-size comparison on the AUV: `auv-{mode.step_effect[0]}-*` over {mode.step_effect[1]:g} s at "
             f"h = {', '.join(f'{h:g}' for h in mode.step_effect[2])} s.",
             "- Readings: " + "; ".join(f"`{name}`: {text}" for name, (text, _, _) in READINGS.items()) + ".",
             "- Metric definitions: see `auv_cosim/study/metrics.py` (chattering RMS = RMS of u minus its centred 50 "
             "ms moving average; du sign changes per second; settling band 2 % of the depth step).", ""]
    if mode.name == "quick":
        lines += ["**Quick mode**: shorter horizons and fewer variants than the paper; verdicts below are for these "
                  "coarse settings only. Run `auv-cosim report` for the full version.", ""]
    return lines


def _rules_section():
    amplitudes = reference_amplitudes()
    return ["## Rules", "",
            f"- converges: max|x| over the last quarter <= {CONVERGED:g}; does not converge: >= {NOT_CONVERGED:g}.",
            f"- smooth compared to X: chattering RMS ratio X / self >= {SMOOTHER:g}.",
            f"- tracks precisely: the RMS tracking error (psi - psi_r, z - z_r over t >= {AUV_TRANSIENT:g} s) is "
            f"at most {PRECISE:.0%} of the reference amplitude (depth step {amplitudes['diving']:g} m, "
            f"heading amplitude {amplitudes['steering']:g} rad); fails to track: >= {PRECISE:.0%}.",
            f"- better accuracy than the others: RMS tracking error <= {BETTER:g} x the better of the two others'.",
            f"- deteriorates: fast-current RMS tracking error >= {DETERIORATES:g} x the slow-current one.",
            f"- estimates e precisely: RMS(e - e_hat) <= {ESTIMATES:g} x RMS(e).",
            f"- faster convergence: depth settling time (2 % band) <= the others' best + {SETTLING_SLACK:g} s.",
            f"- within acceptable control signals: max|u| <= {metrics.FIN_LIMIT} rad (fin limit).",
            "- A claim is evaluated under the default setting and under every other setting that changes one of "
            "the runs its checks use; a setting marked * was simulated for part of the claim's runs only (the "
            "other checks keep their default runs). Verdict: holds (passes under every setting evaluated), "
            "holds only under <settings> (passes under some), does not hold (passes under none).", ""]


def _claims_section(verdicts):
    lines = ["## Claims in detail", ""]
    for claim, (evaluated, verdict) in verdicts:
        lines += [f"### {claim.source}: \"{claim.quote}\"", "", f"Rule: {claim.rule}. **Verdict: {verdict}.**", ""]
        for setting, checks, scope, passed in evaluated:
            part = " - applied to the checks whose runs it has, the others at default" if scope else ""
            lines.append(f"- `{setting.name}` ({setting.text}){part}: {'passes' if passed else 'fails'}")
            lines += [f"  - {'ok' if c.passed else 'FAIL'}: {c.text()}" for c in checks]
        lines.append("")
    return lines


def _benchmark_section(results):
    mode = results.mode
    rows = []
    for scenario in PAPER_BENCHMARK_CURRENTS:
        for controller in PAPER_CONTROLLERS:
            for reading in ("default",) + mode.benchmark_readings:
                for h in (mode.benchmark_step,) + (mode.benchmark_coarse_steps if reading == "default" else ()):
                    run = results.run("benchmark", scenario, controller, reading, step=h)
                    if results.has(run):
                        rows.append((BENCHMARK_DISTURBANCES[scenario], label(controller), reading, f"{h:g}")
                                    + tuple(cell(results, run, "states", metric) for metric in (
                                        "last_quarter_max", "chatter_rms", "du_sign_changes_per_s",
                                        "u_variation_per_s", "u_rms", "estimation_rms")))
    return ["## Benchmark metrics", "",
            table_md(("d", "controller", "reading", "h [s]", "max|x| last quarter", "chatter RMS",
                      "du sign changes/s", "TV(u)/s", "RMS u", "RMS(e - e_hat)"), rows), ""]


AUV_TABLE_METRICS = ("tracking_rms", "tracking_iae", "tracking_max", "settling_max", "u_rms", "u_max", "chatter_rms",
                     "du_sign_changes_per_s", "time_over_limit", "estimation_rms")


def _auv_section(results):
    rows = []
    for run in results.outcomes:
        if run.family != "auv":
            continue
        for plane in PLANES:
            rows.append((run.scenario, plane, label(run.controller), run.reading, f"{run.step:g}", f"{run.stop_time:g}")
                        + tuple("" if metric == "settling_max" and plane != "diving"
                                else cell(results, run, plane, metric) for metric in AUV_TABLE_METRICS))
    rows.sort(key=lambda r: (r[0], r[1], r[3] != "default", r[3], -float(r[4]), r[2], -float(r[5])))
    return ["## AUV metrics", "",
            table_md(("current", "plane", "controller", "reading", "h [s]", "T [s]", "RMS error", "IAE", "max error",
                      "settling [s]", "RMS u", "max u", "chatter RMS", "du sign ch./s", f"time |u| > {metrics.FIN_LIMIT:g}",
                      "RMS(e - e_hat)"), rows), ""]


def baseline_section(results):
    """The table's other controllers (the LQI baseline, ...) beside the paper's best under each current and plane."""
    if not BASELINE_CONTROLLERS:
        return []
    metrics_shown = ("tracking_rms", "u_max", "chatter_rms", "time_over_limit")
    rows = []
    for scenario in PAPER_AUV_CURRENTS:
        for plane in PLANES:
            paper = {c: results.measured(results.run("auv", scenario, c), plane, "tracking_rms") for c in PAPER_CONTROLLERS}
            best = min(paper, key=lambda c: paper[c] if paper[c] == paper[c] else float("inf"))
            for controller in BASELINE_CONTROLLERS + (best,):
                run = results.run("auv", scenario, controller)
                shown = label(controller) + (" (best of the paper's)" if controller == best else "")
                rows.append((scenario, plane, shown) + tuple(cell(results, run, plane, m) for m in metrics_shown))
    return ["## Beside the paper: the table's other controllers", "",
            "Controllers of the scenario table that the paper does not have, under its currents and settings "
            "(default reading), next to the paper's controller with the lowest RMS tracking error on the same "
            "plane. No claim judges them.", "",
            table_md(("current", "plane", "controller", "RMS error", "max u", "chatter RMS", f"time |u| > {metrics.FIN_LIMIT:g}"),
                     rows), ""]


def step_effect_section(results):
    """Chattering and accuracy against the communication step: benchmark fast disturbance and one AUV current."""
    mode = results.mode
    switching = ("chatter_rms", "du_sign_changes_per_s", "u_variation_per_s")
    rows = []
    for h in (mode.benchmark_step,) + mode.benchmark_coarse_steps:
        for controller in PAPER_CONTROLLERS:
            run = results.run("benchmark", "fast", controller, step=h)
            rows.append((f"benchmark {BENCHMARK_DISTURBANCES['fast']}", "states", label(controller), f"{h:g}",
                         f"{run.stop_time:g}", "max|x| " + cell(results, run, "states", "last_quarter_max"))
                        + tuple(cell(results, run, "states", metric) for metric in switching))
    scenario, stop, steps = mode.step_effect
    for plane in PLANES:
        for h in steps:
            for controller in PAPER_CONTROLLERS:
                run = results.run("auv", scenario, controller, step=h, stop_time=stop)
                rows.append((f"AUV {scenario}", plane, label(controller), f"{h:g}", f"{stop:g}",
                             "RMS error " + cell(results, run, plane, "tracking_rms"))
                            + tuple(cell(results, run, plane, metric) for metric in switching))
    lines = ["## Communication step and chattering", "",
             table_md(("system", "plane", "controller", "h [s]", "T [s]", "accuracy", "chatter RMS",
                       "du sign changes/s", "TV(u)/s"), rows), ""]
    coarse, fine = max(steps), min(steps)
    for plane in PLANES:
        values = {h: [results.value(results.run("auv", scenario, "sta", step=h, stop_time=stop), plane, metric)
                      for metric in ("chatter_rms", "u_variation_per_s")] for h in (coarse, fine)}
        chatter, variation = (values[fine][i] / values[coarse][i] for i in (0, 1))
        lines.append(f"- {label('sta')}, AUV {scenario} {plane}: from h = {coarse:g} to {fine:g} s the chattering "
                     f"RMS changes by a factor {fmt(chatter)} while the total variation of u per second changes by "
                     f"{fmt(variation)} (switching amplitude shrinks with h, the switching itself does not go away).")
    lines.append("")
    return lines


def fin_saturation_section(results):
    """What clamping the fins at +-metrics.FIN_LIMIT changes, next to how far the free commands exceed it."""
    scenarios, controllers = results.mode.fin_saturation
    rows, imprecise_free, imprecise_clamped, total = [], 0, 0, 0
    for scenario in scenarios:
        for plane in PLANES:
            for controller in controllers:
                free = results.run("auv", scenario, controller)
                clamped = results.run("auv", scenario, controller, "fin-saturation")
                scale = reference_amplitudes()[plane]
                relative = results.measured(clamped, plane, "tracking_rms") / scale
                total += 1
                imprecise_free += not results.measured(free, plane, "tracking_rms") / scale <= PRECISE
                imprecise_clamped += not relative <= PRECISE
                rows.append((scenario, plane, label(controller), cell(results, free, plane, "u_max"),
                             cell(results, free, plane, "time_over_limit"), cell(results, free, plane, "tracking_rms"),
                             cell(results, clamped, plane, "tracking_rms"), fmt(relative)))
    return [f"## Fin saturation (+-{metrics.FIN_LIMIT:g} rad)", "",
            table_md(("current", "plane", "controller", "max|u| free [rad]", f"time |u| > {metrics.FIN_LIMIT:g} (free)",
                      "RMS error free", "RMS error clamped", "RMS error clamped / amplitude"), rows), "",
            f"- With the plant's fins clamped (controllers unchanged, so their integrators wind up), "
            f"{imprecise_clamped} of {total} plane runs do not track precisely (RMS error > {PRECISE:.0%} of the "
            f"amplitude; with free fins {imprecise_free} of {total}): the currents "
            "(49)-(51), in input units, need more than the fin limit (the slow current alone is 1 rad).", ""]


def _notes_section(results):
    settle = results.value(results.run("auv", "slow", "sta"), "diving", "settling_reference")
    floors = {plane: ", ".join(f"{label(c)} {fmt(tracking_floor(results, plane, c))} {unit}"
                               for c in PAPER_CONTROLLERS) for plane, unit in (("steering", "rad"), ("diving", "m"))}
    lines = ["Notes on the measured numbers:", "",
             f"- The depth reference itself needs {fmt(settle)} s to settle inside the 2 % band after each step "
             "(smoothed steps): settling times are bounded below by it.",
             f"- Tracking floor: with no current and no uncertainty (reading `nominal`) the RMS tracking error is, "
             f"heading: {floors['steering']}; depth: {floors['diving']} (over t >= {AUV_TRANSIENT:g} s; on the "
             "heading mostly the end of the start-up transient, the vehicle starting at rest while the reference "
             "turns). Both references are trajectories of the nominal planes (the sway reference v_r is the nominal "
             "sway response to the heading), so the tracking errors above are what the current and the uncertainty "
             "cause.",
             "- Failed runs (a loop that diverges until an FMU reports a non-finite control) show as 'diverged'; "
             "every check on them fails.", ""]
    failed = [(run, outcome["status"]) for run, outcome in results.outcomes.items() if outcome["status"] != "ok"]
    if failed:
        lines += ["Runs that failed:", ""] + [f"- `{run.key}`: {status}" for run, status in failed] + [""]
    return lines


def write_report_md(results, verdicts, out, wall, jobs, sections=()):
    """out/report.md: settings, verdicts, rules, every claim's checks, the metric tables, notes, the lines of
    further sections (beside the paper: the real fins, auv_cosim.study.report.fins) and figures."""
    lines = _settings_section(results, wall, jobs)
    lines += ["## Verdicts", "", verdict_table(verdicts, settings(results.mode)), ""]
    lines += _rules_section() + _claims_section(verdicts) + _benchmark_section(results) + _auv_section(results)
    lines += baseline_section(results) + step_effect_section(results) + fin_saturation_section(results)
    lines += _notes_section(results) + list(sections)
    lines += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in sorted(Path(out).glob("*.png"))] + [""]
    path = Path(out) / "report.md"
    path.write_text("\n".join(lines))
    return path


# --- the README section ---------------------------------------------------------------------------------

def readme_section(verdicts, all_settings, mode, summary, folder):
    """Markdown for a README: the summary figure (linked relative to folder), the verdict table, its settings."""
    link = Path(os.path.relpath(Path(summary).resolve(), Path(folder).resolve())).as_posix()
    lines = []
    if mode.name == "quick":
        lines += ["**Quick mode**: shorter horizons and fewer variants than the paper; verdicts are for these coarse "
                  "settings only.", ""]
    lines += [f"![summary]({link})", "", verdict_table(verdicts, all_settings), ""]
    return "\n".join(lines)


def readme_markers(path):
    """(lines, index of the begin marker, index of the end marker) of a markdown file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--readme {path}: no such file")
    lines = path.read_text().splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.strip() == README_BEGIN]
    ends = [i for i, line in enumerate(lines) if line.strip() == README_END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise ValueError(f"--readme {path}: needs one line '{README_BEGIN}' and, after it, one line '{README_END}' "
                         f"(found {len(begins)} and {len(ends)})")
    return lines, begins[0], ends[0]


def update_readme(path, verdicts, all_settings, mode, summary):
    """Replace the lines between the report markers of the markdown file at path with the README section."""
    lines, begin, end = readme_markers(path)
    section = readme_section(verdicts, all_settings, mode, summary, Path(path).parent)
    Path(path).write_text("".join(lines[:begin + 1]) + section.rstrip("\n") + "\n" + "".join(lines[end:]))
    return Path(path)
