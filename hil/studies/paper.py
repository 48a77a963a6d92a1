"""``hil paper``: every scenario, table and figure of SPEC §5 beside the paper's numbers.

Runs all cases in parallel (``hil.studies.sweep``), then writes ``DIR/README.md`` (ours, the
paper's, the difference, a one-line verdict per item) and PNG figures in the paper's layout. With
``bus=True`` every controlled case runs over the lock-step rig on python-can ``virtual``
instead of in-process (uncontrolled cases have no ECU and stay in-process); the numbers are
the same, which the tests check.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.analysis.html_index import write_index  # noqa: E402
from hil.errors import HilError  # noqa: E402
from hil.studies.engine import ClusterSpec  # noqa: E402
from hil.studies.provenance import header  # noqa: E402
from hil.studies.sweep import Case, run_cases  # noqa: E402
from plant.design_model import design_model  # noqa: E402
from plant.params import default_params  # noqa: E402

__all__ = ["PAPER_TABLE3", "paper_cases", "write_paper"]

#: Table 3: gain -> (overshoot %, time of overshoot s); 235: none
PAPER_TABLE3: dict[int, tuple[float | None, float | None]] = {
    500: (27.0, 0.264), 350: (21.0, 0.220), 330: (18.0, 0.210), 290: (11.0, 0.192),
    270: (7.0, 0.183), 260: (2.3, 0.180), 235: (None, None)}
#: Eqs. 29-32, 1st gear
PAPER_TF = {"y/Tf num": [0.2825, 20.15], "den": [1.0, 3.766, 268.6],
            "y/Tt num": [-0.006927, -0.02177, -1.553]}
PAPER_DC = {"dc_gain_engine": 0.075018, "dc_gain_load": -0.0057819}

_PLOT = ("t_s", "accel_m_s2", "clutch_torque_nm", "clamp_force_n", "clamp_cmd_n", "slip_rad_s",
         "gain_raw")
_CONST = "schedule=constant"


def paper_cases(bus: bool = False, reduced: bool = False) -> list[Case]:
    """The cases of the report; ``reduced`` keeps one of each kind (for quick checks)."""
    cases = []

    def add(label: str, scenario: str, *params: str, control: bool = True) -> None:
        # the reproduction is the paper's controller, whatever the shipped default
        law = () if not control or any(p.startswith("law=") for p in params) else (_PAPER,)
        cases.append(Case(scenario, (*law, *params), control, bus, _PLOT, label))

    gears = (1,) if reduced else (1, 2, 3)
    for g in gears:
        add(f"ol-g{g}", "tip-in", f"gear={g}", control=False)
    add("s1-open", "tip-in", control=False)
    add("s1-k250", "tip-in", _CONST)
    add("s2-open", "tip-in-backlash", control=False)
    add("s2-k150", "tip-in-backlash", _CONST)
    add("s3-open", "tip-out", control=False)
    add("s3-k20", "tip-out", _CONST)
    gains = (500, 290, 235) if reduced else tuple(PAPER_TABLE3)
    for k in gains:
        add(f"t3-k{k}", "tip-in", _CONST, f"gain={k}")
        # the same with a 1.5x stiffer tyre: less slip lead against the ECU's 40 ms window
        add(f"t3-k{k}-stiff", "tip-in", _CONST, f"gain={k}", "tyre_stiffness_scale=1.5")
    add("gp-s1", "tip-in", "schedule=paper")
    add("gp-s2", "tip-in-backlash", "schedule=paper")
    add("gp-s1-inside", "tip-in", "schedule=paper", "gain_form=inside")
    add("gp-s1-uncapped", "tip-in", "schedule=paper", "gain_max=5000")
    add("lag-s1", "tip-in", _CONST, "actuator_tau_s=0.1")
    add("mu-up", "tip-in", _CONST, "mu_scale=1.1")
    add("mu-down", "tip-in", _CONST, "mu_scale=0.9")
    if not reduced:
        add("g2-k250", "tip-in", _CONST, "gear=2")
        add("g3-k250", "tip-in", _CONST, "gear=3")
    for label, scenario, *extra in _ROBUST_CASES:  # the same cases, the robust controller
        add(f"ff-{label}", scenario, _FF, *extra)
    return cases


EVENT_S = 0.5  # the shipped scenarios' event time
_FF = "law=feedforward"
_PAPER = "law=paper"
#: (label, scenario, params): the paper's cases again with the feed-forward law
_ROBUST_CASES = (("s1", "tip-in"), ("s2", "tip-in-backlash"), ("s3", "tip-out"),
                 ("lag-s1", "tip-in", "actuator_tau_s=0.1"), ("mu-down", "tip-in", "mu_scale=0.9"),
                 ("g2", "tip-in", "gear=2"), ("g3", "tip-in", "gear=3"))
#: the paper-law run each robust case is compared with
_PAPER_TWIN = {"s1": "s1-k250", "s2": "s2-k150", "s3": "s3-k20", "lag-s1": "lag-s1",
               "mu-down": "mu-down", "g2": "g2-k250", "g3": "g3-k250"}


def _fmt(x: float | None, nd: int = 3) -> str:
    return "-" if x is None else f"{x:.{nd}g}" if abs(x) < 1e4 else f"{x:.0f}"


def _pct(ours: float, paper: float) -> str:
    return f"{100.0 * (ours - paper) / abs(paper):+.2f} %"


def _fig(path: Path, panels: list[tuple[str, list[tuple[dict[str, Any], str, str]]]],
         title: str) -> None:
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.6 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (ylabel, lines) in zip(axes, panels, strict=True):
        for res, key, label in lines:
            s = res["series"]
            if key in s:  # the rig's trace is the plant's: no ECU-internal series
                ax.plot(s["t_s"], s[key], label=label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_paper(out_dir: str | Path, *, bus: bool = False, jobs: int | None = None,
                reduced: bool = False, progress: Any = None,
                cluster: ClusterSpec | None = None) -> dict[str, Any]:
    """Run everything and write the report; returns the numbers (also in results.json)."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HilError(f"--out {out}: {exc.strerror}") from None
    t0 = time.perf_counter()
    cases = paper_cases(bus, reduced)
    kwargs = {} if progress is None else {"progress": progress}
    results = run_cases(cases, jobs, cluster=cluster, **kwargs)
    wall = time.perf_counter() - t0
    r = {res["label"]: res for res in results}
    where = "over the lock-step rig (virtual)" if bus else "in-process"
    lines = header("Reproduction of Mashadi & Badrykoohi (2015)",
                   f"hil paper{' --bus' if bus else ''}")
    lines += [f"{len(cases)} runs, {where}, {wall:.1f} s wall. Every number below is "
              "measured by this run.", ""]
    summary: dict[str, Any] = {"wall_s": wall, "bus": bus, "runs": {}}
    for label, res in r.items():
        summary["runs"][label] = {k: v for k, v in res.items() if k != "series"}
    lines += design_model_section()
    lines += _open_loop_section(r, out)
    lines += _controlled_section(r, out)
    lines += _table3_section(r, out)
    factors, section = _gain_programme_section(r, out)
    summary["gain_programme_factor"] = factors
    lines += section
    lines += _sensitivity_section(r, out)
    lines += _robust_section(r)
    lines += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in sorted(out.glob("fig*.png"))]
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    write_index(out, "Paper reproduction")
    (out / "results.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


Runs = dict[str, dict[str, Any]]


def design_model_section() -> list[str]:
    """Eqs. 29-32 against our design model, as a Markdown table and a verdict."""
    dm = design_model(default_params(), 1)
    lines = ["## Design model, Eqs. 29-32 (1st gear)", "",
             "| coefficient | paper | ours | difference |", "|---|---|---|---|"]
    ours = {"y/Tf num": dm.tf_engine[0], "den": dm.tf_engine[1], "y/Tt num": dm.tf_load[0]}
    worst = 0.0
    for key, paper_vals in PAPER_TF.items():
        for i, (p, o) in enumerate(zip(paper_vals, ours[key], strict=True)):
            if p == 1.0 and key == "den" and i == 0:
                continue
            worst = max(worst, abs(o - p) / abs(p))
            lines.append(f"| {key} [{i}] | {p:g} | {o:.6g} | {_pct(o, p)} |")
    for key, p in PAPER_DC.items():
        o = getattr(dm, key)
        worst = max(worst, abs(o - p) / abs(p))
        lines.append(f"| {key} | {p:g} | {o:.6g} | {_pct(o, p)} |")
    return lines + ["", f"Verdict: reproduced within {100 * worst:.2f} %; the paper's digits fit "
                    "Ic = Iw + m rw^2 (one wheel) better, we keep Eq. 16 (two wheels).", ""]


def _open_loop_section(r: Runs, out: Path) -> list[str]:
    gears = [g for g in (1, 2, 3) if f"ol-g{g}" in r]
    lines = ["## S0: open-loop tip-in, gears (Figs. 9, 11)", "",
             "| gear | overshoot % | shuffle Hz | design model Hz |", "|---|---|---|---|"]
    for g in gears:
        k = r[f"ol-g{g}"]
        lines.append(f"| {g} | {_fmt(k['overshoot_pct'])} | {_fmt(k['oscillation_hz'])} | "
                     f"{design_model(default_params(), g).damped_frequency_hz:.3g} |")
    if len(gears) == 3:
        freqs = [r[f"ol-g{g}"]["oscillation_hz"] for g in gears]
        overs = [r[f"ol-g{g}"]["overshoot_pct"] for g in gears]
        ok = freqs[0] < freqs[1] < freqs[2] and overs[0] > overs[1] > overs[2]
        lines += ["", f"Verdict: {'reproduced' if ok else 'NOT reproduced'}: higher gear, higher "
                  "frequency, smaller amplitude (Fig. 11). Fig. 9 has no data to compare.", ""]
    _fig(out / "fig09_11_open_loop.png",
         [("accel [m/s²]", [(r[f"ol-g{g}"], "accel_m_s2", f"gear {g}") for g in gears])],
         "Figs. 9/11: tip-in 10 -> 90 Nm, no control")
    return lines


def _controlled_section(r: Runs, out: Path) -> list[str]:
    lines = ["## Controlled scenarios (Figs. 14-27)", "",
             "| scenario | paper | overshoot % open -> ours | settling s open -> ours | "
             "slip area rad | relock s | verdict |", "|---|---|---|---|---|---|---|"]
    for name, ctrl, fig_name, claim in (
            ("S1 tip-in", "s1-k250", "fig14_17_s1.png", "K = 250 removes shunt and shuffle"),
            ("S2 backlash", "s2-k150", "fig19_22_s2.png", "K = 150 removes the oscillation"),
            ("S3 tip-out", "s3-k20", "fig24_27_s3.png", "K = 20 removes the oscillation")):
        op, c = r[ctrl.split("-")[0] + "-open"], r[ctrl]
        cut = 1 - c["overshoot_pct"] / op["overshoot_pct"] if op["overshoot_pct"] else 0.0
        faster = op["settling_s"] / c["settling_s"] if c["settling_s"] else float("inf")
        verdict = ("reproduced" if cut >= 0.8 and faster >= 2 else
                   "partly" if cut >= 0.5 else "NOT reproduced")
        lines.append(f"| {name} | {claim} | {_fmt(op['overshoot_pct'])} -> "
                     f"{_fmt(c['overshoot_pct'])} ({100 * cut:.0f} % cut) | "
                     f"{_fmt(op['settling_s'])} -> {_fmt(c['settling_s'])} ({faster:.1f}x) | "
                     f"{_fmt(c['slip_area_rad'])} | {_fmt(c['relock_s'])} | {verdict} |")
        _fig(out / fig_name, [
            ("accel [m/s²]", [(op, "accel_m_s2", "without control"),
                              (c, "accel_m_s2", "with control")]),
            ("clutch torque [N m]", [(c, "clutch_torque_nm", "transmitted")]),
            ("clamp force [N]", [(c, "clamp_cmd_n", "request"), (c, "clamp_force_n", "actual")]),
            ("slip [rad/s]", [(c, "slip_rad_s", "slip")])], f"{name}: {claim}")
    return lines + [""]


def _robust_section(r: Runs) -> list[str]:
    """The paper's cases with the feed-forward law (``--param law=feedforward``) beside the
    paper's controller: the reproduction above stays the paper's."""
    lines = ["## The same cases with the feed-forward law", "",
             "The paper's constant-gain runs above against the feed-forward law "
             "(`--param law=feedforward`; `hil robust` measures it over the whole matrix).", "",
             "| case | controller | first-peak shunt % | hump % | relock s | slip energy J | "
             "lock-up jerk m/s³ |", "|---|---|---|---|---|---|---|"]
    for label, *_ in _ROBUST_CASES:
        for name, key in (("paper", _PAPER_TWIN[label]), ("feed-forward", f"ff-{label}")):
            if key not in r:
                continue
            k = r[key]
            lines.append(f"| {label} | {name} | {_fmt(k['shunt_pct'])} | {_fmt(k['hump_pct'])} "
                         f"| {_fmt(k['relock_s'])} | {_fmt(k['slip_energy_j'])} | "
                         f"{_fmt(k['lockup_jerk_m_s3'])} |")
    return lines + [""]


def _table3_section(r: Runs, out: Path) -> list[str]:
    lines = ["## Table 3: S1 with constant gains (Figs. 28-29)", "",
             "| K | paper overshoot % | ours (first peak) % | paper t s | ours t s | "
             "ours, 1.5x stiffer tyre % |", "|---|---|---|---|---|---|"]
    gains = [gain for gain in PAPER_TABLE3 if f"t3-k{gain}" in r]
    shunts, earlier = [], []
    for gain in gains:
        po, pt = PAPER_TABLE3[gain]
        res = r[f"t3-k{gain}"]
        shunts.append(res["shunt_pct"])
        if pt is not None and res["t_shunt_s"] is not None:
            earlier.append(pt - res["t_shunt_s"])
        stiff = r.get(f"t3-k{gain}-stiff")
        lines.append(f"| {gain} | {_fmt(po)} | {_fmt(res['shunt_pct'])} | {_fmt(pt)} | "
                     f"{_fmt(res['t_shunt_s'])} | "
                     f"{_fmt(stiff['shunt_pct']) if stiff else '-'} |")
    rising = all(a >= b for a, b in zip(shunts, shunts[1:], strict=False))
    none_low = shunts[-1] == 0.0
    timing = (f"{min(earlier):.2f} to {max(earlier):.2f} s earlier" if earlier else
              "not comparable")
    lines += ["", f"Verdict: shape {'reproduced' if rising and none_low else 'NOT reproduced'}: "
              "overshoot rises with K and is absent at K = 235. Our peaks come "
              f"{timing} than the paper's: its full model (unpublished tyre data, clutch "
              "radius, clamp range) differs, and our ECU measures acceleration through a 40 ms "
              "wheel-speed difference at 10 ms. The controlled shunt depends on the tyre: its "
              "slip leads the wheel speed ahead of the car and offsets part of that 40 ms lag; "
              "with a 1.5x stiffer tyre (last column) the lead shrinks and the shunt grows.",
              ""]
    _fig(out / "fig28_29_gains.png", [
        ("accel [m/s²]", [(r[f"t3-k{k}"], "accel_m_s2", f"K = {k}") for k in gains]),
        ("slip [rad/s]", [(r[f"t3-k{k}"], "slip_rad_s", f"K = {k}") for k in gains])],
        "Figs. 28-29: constant gains on S1")
    return lines


def _gain_programme_section(r: Runs, out: Path) -> tuple[dict[str, float], list[str]]:
    lines = ["## Gain programmes, Eqs. 35-36 (Figs. 30-35)", "",
             "| case | slip area rad | friction J | overshoot % | relock s |",
             "|---|---|---|---|---|"]
    rows = [("S1 K = 250", "s1-k250"), ("S1 K = 235", "t3-k235"), ("S1 Eq. 35 (gain after)",
            "gp-s1"), ("S1 Eq. 35 (gain inside)", "gp-s1-inside"),
            ("S1 Eq. 35 uncapped (gain_max 5000)", "gp-s1-uncapped"), ("S2 K = 150", "s2-k150"),
            ("S2 Eq. 36 (gain after)", "gp-s2")]
    for name, key in rows:
        if key in r:
            c = r[key]
            lines.append(f"| {name} | {_fmt(c['slip_area_rad'])} | {_fmt(c['slip_energy_j'])} | "
                         f"{_fmt(c['overshoot_pct'])} | {_fmt(c['relock_s'])} |")
    f1 = r["s1-k250"]["slip_area_rad"] / r["gp-s1"]["slip_area_rad"]
    f2 = r["s2-k150"]["slip_area_rad"] / r["gp-s2"]["slip_area_rad"]
    humps = sorted((r["gp-s1"]["overshoot_pct"], r["gp-s2"]["overshoot_pct"]))
    lines += ["", f"Verdict: slip area cut {f1:.1f}x on S1 and {f2:.1f}x on S2 (paper: ~10x): "
              "smaller than claimed. Only the gain *after* the integrator cuts it; closing the "
              "slip needs If*slip of torque impulse, which the car feels as a "
              f"{humps[0]:.1f}-{humps[1]:.1f} % hump." + _uncapped_sentence(r), ""]
    _fig(out / "fig30_35_gain_programs.png", [
        ("accel [m/s²]", [(r["gp-s1"], "accel_m_s2", "S1 Eq. 35"),
                          (r["gp-s2"], "accel_m_s2", "S2 Eq. 36")]),
        ("gain K [0.1 N m s/rad]", [(r["gp-s1"], "gain_raw", "S1 Eq. 35"),
                                    (r["gp-s2"], "gain_raw", "S2 Eq. 36")]),
        ("slip [rad/s]", [(r["gp-s1"], "slip_rad_s", "S1 Eq. 35"),
                          (r["s1-k250"], "slip_rad_s", "S1 K = 250"),
                          (r["gp-s2"], "slip_rad_s", "S2 Eq. 36")])],
        "Figs. 30-35: gain programmes")
    return {"s1_vs_k250": f1, "s2_vs_k150": f2}, lines


def _lag_sentence(lag: dict[str, Any]) -> str:
    """Why the lag's overshoot grows: the actuator's clamp at the first peak."""
    series, t_peak = lag.get("series", {}), lag.get("t_shunt_s") or lag.get("t_peak_s")
    if t_peak is None or "clamp_force_n" not in series:
        return ""
    t = np.asarray(series["t_s"])
    k = int(np.argmin(np.abs(t - (EVENT_S + t_peak))))
    return (f" It is the slowed release from full clamp: at the first peak ({t_peak:.2f} s "
            f"after the event) the actuator still applies {series['clamp_force_n'][k]:.0f} N "
            f"against a request of {series['clamp_cmd_n'][k]:.0f} N, so the clutch stays "
            "locked through the shunt.")


def _uncapped_sentence(r: Runs) -> str:
    """How much of the programme's slip cut the 500 N m s/rad cap costs."""
    if "gp-s1-uncapped" not in r:
        return ""
    f = r["s1-k250"]["slip_area_rad"] / r["gp-s1-uncapped"]["slip_area_rad"]
    return (f" The cap of 500 N m s/rad is not what holds it back: without it (gain_max 5000) "
            f"the S1 cut is {f:.1f}x.")


def _sensitivity_section(r: Runs, out: Path) -> list[str]:
    base = r["s1-k250"]
    lines = ["## Sensitivity (Figs. 36-39) and higher gears", "",
             "| case | overshoot % | settling s | slip area rad | paper |",
             "|---|---|---|---|---|"]
    sens = [("S1 K = 250", "s1-k250", ""),
            ("actuator lag T = 0.1 s", "lag-s1", "output barely changes, slip grows"),
            ("mu +10 %", "mu-up", "output not noticeably changed"),
            ("mu -10 %", "mu-down", "output not noticeably changed"),
            ("2nd gear, K = 250", "g2-k250", "not shown"), ("3rd gear, K = 250", "g3-k250",
                                                             "not shown")]
    for name, key, claim in sens:
        if key in r:
            c = r[key]
            lines.append(f"| {name} | {_fmt(c['overshoot_pct'])} | {_fmt(c['settling_s'])} | "
                         f"{_fmt(c['slip_area_rad'])} | {claim} |")
    lag, up, down = r["lag-s1"], r["mu-up"], r["mu-down"]
    lag_ok = lag["slip_area_rad"] > base["slip_area_rad"]
    lines += ["", f"Verdict: actuator lag {'reproduced' if lag_ok else 'NOT reproduced'}"
              f" (slip area {base['slip_area_rad']:.1f} -> {lag['slip_area_rad']:.1f} rad, "
              f"overshoot {base['overshoot_pct']:.1f} -> {lag['overshoot_pct']:.1f} %); "
              f"friction +-10 %: overshoot {down['overshoot_pct']:.1f} / {up['overshoot_pct']:.1f} "
              f"% against {base['overshoot_pct']:.1f} %." + _lag_sentence(lag), ""]
    _fig(out / "fig36_37_actuator_lag.png", [
        ("accel [m/s²]", [(base, "accel_m_s2", "no lag"), (lag, "accel_m_s2", "T = 0.1 s")]),
        ("slip [rad/s]", [(base, "slip_rad_s", "no lag"), (lag, "slip_rad_s", "T = 0.1 s")])],
        "Figs. 36-37: actuator lag")
    _fig(out / "fig38_39_friction.png", [
        ("accel [m/s²]", [(down, "accel_m_s2", "mu -10 %"), (base, "accel_m_s2", "nominal"),
                          (up, "accel_m_s2", "mu +10 %")]),
        ("slip [rad/s]", [(down, "slip_rad_s", "mu -10 %"), (base, "slip_rad_s", "nominal"),
                          (up, "slip_rad_s", "mu +10 %")])], "Figs. 38-39: clutch friction")
    return lines
