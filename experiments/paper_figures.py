"""Reproduce every figure of Sakka et al. (2015) and compare the paper's stated numbers.

Writes PNGs into experiments/output/paper_figures/ (ignored by git) and
experiments/PAPER_COMPARISON.md. Uses only the public API. Run:

    python experiments/paper_figures.py
"""

from pathlib import Path

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxfatigue as jf  # noqa: E402
from jaxfatigue import plotting  # noqa: E402

HERE = Path(__file__).parent
OUT = HERE / "output" / "paper_figures"


def save(fig, name):
    fig.savefig(OUT / f"{name}.png", dpi=110)


def first_crossing_of_zero(t, y):
    s = np.sign(y)
    idx = np.nonzero(s[1:] != s[:-1])[0]
    if len(idx) == 0:
        return None
    i = idx[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def fmt_risk(seconds):
    return f"{seconds / 60:.1f} min" if np.isfinite(seconds) else "not reached"


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    op = jf.winter_operator()
    t20, t10 = jf.paper_task("20cm"), jf.paper_task("10cm")
    s20 = jf.simulate(t20, op)
    s20c = jf.simulate(t20, op, assignment=jf.Assignment(mvc="constant"))
    s10 = jf.simulate(t10, op)
    s20_signed = jf.simulate(t20, op, assignment=jf.Assignment("phase_signed"))
    long20 = jf.simulate(jf.Task(duration=180 * 60.0), op)
    long20c = jf.simulate(
        jf.Task(duration=180 * 60.0), op, assignment=jf.Assignment(mvc="constant")
    )

    # Figures 5–7: joint motion, torques and Γ_MVC over one cycle (20 cm task).
    save(plotting.figure_joint_motion(s20), "fig05_joint_motion_one_cycle")
    save(plotting.figure_torques(s20), "fig06_torques_one_cycle")
    save(plotting.figure_mvc(s20), "fig07_mvc_one_cycle")
    # Figure 8: Γcem at the elbow over three cycles, with a zoom on the pulling phases.
    fig = plotting.figure_capacity(s20, "elbow", t_max=30.0, minutes=False)
    save(fig, "fig08a_elbow_cem_three_cycles")
    t = np.asarray(s20.t)
    w = (t <= 30.0) & (np.asarray(s20.phase) == 1)
    fig = plotting.figure_capacity(s20, "elbow", t_max=30.0, minutes=False)
    ax = fig.axes[0]
    cem = np.asarray(s20.cem)[w, 1, 1]
    ax.set_ylim(cem.min() - 0.02, cem.max() + 0.02)
    ax.set_title("elbow: zoom on the pulling phases (Γcem of the pull group)")
    save(fig, "fig08b_elbow_cem_zoom_pull")
    # Figure 9: 37 min at elbow and shoulder; Figure 10: constant Γ_MVC.
    for joint in jf.JOINTS:
        save(plotting.figure_capacity(s20, joint), f"fig09_{joint}_37min")
        save(plotting.figure_capacity(s20c, joint), f"fig10_{joint}_37min_constant_mvc")
        save(plotting.figure_capacity(s10, joint), f"fig11_{joint}_10cm_60min")
    # Figure 12: the 10 cm task's torques and Γ_MVC.
    save(plotting.figure_torques(s10), "fig12b_10cm_torques")
    save(plotting.figure_mvc(s10), "fig12a_10cm_mvc")
    # Figure 3: postures of both tasks.
    save(plotting.figure_posture(t20, op), "fig03a_posture_20cm")
    save(plotting.figure_posture(t10, op), "fig03b_posture_10cm")

    # ---- numbers -------------------------------------------------------------------------
    d20, d10 = (np.asarray(s.summary.elbow_displacement) * 100 for s in (s20, s10))
    r20, r20c = np.asarray(s20.summary.risk_time), np.asarray(s20c.summary.risk_time)
    rl, rlc = np.asarray(long20.summary.risk_time), np.asarray(long20c.summary.risk_time)
    rem = np.asarray(s20.remaining[-1])

    def elbow_zero(sim, phase):
        ts = np.asarray(sim.t)
        on = (ts <= 10.0) & (np.asarray(sim.phase) == phase) & np.asarray(sim.valid)
        z = first_crossing_of_zero(ts[on], np.asarray(sim.torque)[on, 1])
        span = np.asarray(sim.torque)[on, 1]
        return z, span.min(), span.max()

    z20, lo20, hi20 = elbow_zero(s20, 0)
    z10, lo10, hi10 = elbow_zero(s10, 0)
    rows = [
        (
            "Elbow motion, 20 cm task (forward, up)",
            "7 cm, 10 cm",
            f"{d20[0]:.1f} cm, {d20[1]:.1f} cm",
            "Winter segments (MODEL.md) reproduce it.",
        ),
        (
            "Elbow motion, 10 cm task (forward, up)",
            "3 cm, 3 cm",
            f"{d10[0]:.1f} cm, {d10[1]:.1f} cm",
            "Within 1 cm.",
        ),
        (
            "Risk time, elbow (20 cm task, variable Γ_MVC)",
            "≈ 26 min",
            f"push {fmt_risk(rl[1, 0])}, pull {fmt_risk(rl[1, 1])} (180 min run)",
            "See note 1.",
        ),
        (
            "Risk time, shoulder (20 cm task, variable Γ_MVC)",
            "≈ 35 min",
            f"push {fmt_risk(rl[0, 0])}, pull {fmt_risk(rl[0, 1])} (180 min run)",
            "See note 1.",
        ),
        (
            "Risk within the paper's 37 min",
            "elbow 26, shoulder 35",
            f"shoulder {fmt_risk(min(r20[0]))}, elbow {fmt_risk(min(r20[1]))}",
            "See note 1.",
        ),
        (
            "Earliest risk, constant vs variable Γ_MVC",
            "23 vs 25 min (elbow)",
            f"{fmt_risk(rlc.min())} vs {fmt_risk(rl.min())} (shoulder, 180 min run)",
            "Constant Γ_MVC is earlier, as in the paper; see note 2.",
        ),
        (
            "Which phase fatigues more",
            "push, at both joints",
            f"remaining after 37 min: shoulder push {rem[0, 0]:.3f} / pull {rem[0, 1]:.3f}; "
            f"elbow push {rem[1, 0]:.3f} / pull {rem[1, 1]:.3f}",
            "See note 3.",
        ),
        (
            "Where the elbow load is near zero",
            "10 cm task, push phase",
            f"20 cm push: Γ_e from {lo20:.2f} to {hi20:.2f} N·m, zero at t = "
            f"{z20:.2f} s; 10 cm push: {lo10:.2f} to {hi10:.2f} N·m"
            + (f", zero at {z10:.2f} s" if z10 is not None else ", no zero"),
            "See note 4.",
        ),
        (
            "Shoulder torque above elbow torque",
            "always",
            "yes"
            if np.all(np.abs(np.asarray(s20.torque)[:, 0]) > np.abs(np.asarray(s20.torque)[:, 1]))
            else "no",
            "",
        ),
        (
            "Capacity grows under negative load (literal reading)",
            "elbow pull, 10 cm task",
            f"phase_signed, 20 cm: shoulder pull Γcem "
            f"{float(s20_signed.summary.mvc_initial[0, 1]):.1f} → "
            f"{float(s20_signed.summary.cem_final[0, 1]):.1f} N·m",
            "See note 5.",
        ),
    ]
    lines = [
        "# Paper vs jaxfatigue",
        "",
        "Generated by `python experiments/paper_figures.py` (figures in",
        "`experiments/output/paper_figures/`). Paper: Sakka, Chablat, Ma & Bennis, doi:10.1504/",
        "IJHFMS.2015.068117. Our model follows `MODEL.md` (mode `phase`, k = 0.17 / 0.24 min⁻¹,",
        "male 1.88 m, 90 kg, 2 kg tool) unless a row says otherwise.",
        "",
        "| quantity | paper | jaxfatigue | comment |",
        "|---|---|---|---|",
        *[f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows],
        "",
        "## Notes",
        "",
        "1. **Risk times do not match.** With the paper's k and our Lagrangian torques, no group",
        "   reaches its risk within 37 min. The paper's own torque model (Ma 2012) is only cited,",
        "   not given, and its figures are lost, so its Γ_joint cannot be checked. Our loads are",
        f"   small relative to Chaffin's capacities (peak relative load shoulder push "
        f"{float(s20.summary.torque_peak[0, 0] / s20.summary.mvc_initial[0, 0]):.2f}, elbow pull "
        f"{float(s20.summary.torque_peak[1, 1] / s20.summary.mvc_initial[1, 1]):.2f}); to meet",
        "   Γcem = Γ_joint at 26 min the elbow group would need a mean relative load several",
        "   times larger, or k several times larger. The paper's k are an order of magnitude",
        "   below measured rates (≈ 1 min⁻¹, LITERATURE.md), which would bring risk much earlier.",
        "2. Constant Γ_MVC (per joint, the cycle's minimum over both groups) starts every group",
        "   at the lowest capacity and divides by it, so its risk comes earlier, as the paper",
        "   says. Our earliest risk moves from "
        f"{fmt_risk(rl.min())} to {fmt_risk(rlc.min())}; within 37 min: "
        f"{fmt_risk(r20c.min())}.",
        "3. At the shoulder the push group fatigues more, as in the paper. At the elbow our pull",
        "   group fatigues more: pushing needs little elbow torque because the 20 N push (elbow",
        "   extension) nearly cancels the gravity moment of forearm and tool (flexion).",
        "4. The paper places the near-zero elbow load in the 10 cm task's push phase; our elbow",
        "   push torque crosses zero inside the 20 cm task's push phase and stays in extension",
        "   in the 10 cm task. The balance of the push force against gravity at the elbow is",
        "   sensitive to the forearm's mass model and the tool; the paper's is unknown.",
        "5. In `phase_signed` mode (the paper read literally) a group whose torque opposes it",
        "   gains capacity, the 'unrealistic result' of the paper's discussion. With our torques",
        "   it is the shoulder pull group (the shoulder stays in flexion while pulling).",
        "",
    ]
    (HERE / "PAPER_COMPARISON.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
