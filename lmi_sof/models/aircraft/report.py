"""Write the aircraft-model report: ``python -m lmi_sof.models.aircraft.report``.

Produces ``results/aircraft/``: tables (CSV + Markdown) and PNG figures for the modal
frequencies against seed Table 2.2, rigid derivatives against Table 2.4, the panel-convergence
study, the RFA fit errors, the 1-cos gust responses (state space vs exact frequency domain vs
quasi-steady) for L_g = 18, 70, 220 m, and the flutter V-g / V-f diagrams.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .flutter import (  # noqa: E402
    flutter_crossings,
    pk_flutter,
    pk_matched_roots,
    state_space_flutter_speed,
    state_space_roots,
)
from .model import aircraft, load_data  # noqa: E402
from .structure import TARGETS_HZ  # noqa: E402

TABLE_2_4 = pd.DataFrame({"mach": [0.5, 0.6, 0.71, 0.8], "CL_alpha": [3.099, 3.272, 3.559, 3.933],
                          "Cm_alpha": [-2.448, -2.542, -2.690, -2.870],
                          "SM_m": [2.372, 2.319, 2.350, 2.131]})
SEED_PEAK_WRBM = {18: 6e4, 70: 1.2e5, 220: 1e5}


def _md(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        cells = [format(v, floatfmt) if isinstance(v, (float, np.floating)) else str(v)
                 for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(out: Path) -> dict:
    """Compute everything and write ``out``; returns the headline numbers."""
    out.mkdir(parents=True, exist_ok=True)
    nums: dict = {}
    data = load_data()
    raw = data.raw
    t0 = time.perf_counter()
    m_default = aircraft(mach=0.71, q=1.282e4)
    nums["build_s_default"] = time.perf_counter() - t0
    nums["n_states_plant_default"] = m_default.n_states
    t0 = time.perf_counter()
    m = aircraft(mach=0.71, q=1.282e4, aero="roger", n_lags=4)
    nums["build_s"] = time.perf_counter() - t0
    nums["n_states_plant"] = m.n_states
    nums["n_states_raw"] = m.system.n
    m_ms = aircraft(mach=0.71, q=1.282e4, aero="minimum_state", n_lags=8)
    m_qs = aircraft(mach=0.71, q=1.282e4, aero="quasi_steady")
    nums["n_states_ms"] = m_ms.system.n
    nums["n_states_qs"] = m_qs.system.n

    # ---- modal frequencies
    rows = []
    fe = raw["freqs_fe_hz"] if "freqs_fe_hz" in raw else raw["freqs_hz"]
    for name, i in zip(raw["target_names"], raw["target_modes"], strict=True):
        name = str(name)
        f = float(raw["freqs_hz"][i])
        rows.append({"mode (seed Table 2.2)": name, "target_Hz": TARGETS_HZ[name],
                     "model_Hz": f, "error_%": 100 * (f / TARGETS_HZ[name] - 1),
                     "FE_Hz_before_modal_update": float(fe[i]),
                     "model mode type (strain energy)": data.mode_labels[i]})
    modal = pd.DataFrame(rows).sort_values("target_Hz")
    modal.to_csv(out / "modal_frequencies.csv", index=False)
    nums["max_freq_err_%"] = float(modal["error_%"].abs().max())
    allm = pd.DataFrame({"mode": np.arange(1, len(raw["freqs_hz"]) + 1),
                         "f_Hz": raw["freqs_hz"], "type": data.mode_labels})
    allm.to_csv(out / "all_modes.csv", index=False)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(modal["target_Hz"], modal["model_Hz"], "o")
    lim = [0, 35]
    ax.plot(lim, lim, "k--", lw=0.8)
    ax.fill_between(lim, [0.97 * x for x in lim], [1.03 * x for x in lim], alpha=0.2)
    ax.set(xlabel="seed Table 2.2 [Hz]", ylabel="model [Hz]", title="Symmetric elastic modes")
    fig.tight_layout()
    fig.savefig(out / "modal_frequencies.png", dpi=120)
    plt.close(fig)

    # ---- rigid derivatives
    rg = pd.DataFrame(raw["rigid"], columns=["mach", "CL_alpha", "Cm_alpha", "SM_m",
                                             "CH_aileron", "CH_elevator"])
    rig = rg.merge(TABLE_2_4, on="mach", suffixes=("", "_seed"))
    rig["CL_err_%"] = 100 * (rig["CL_alpha"] / rig["CL_alpha_seed"] - 1)
    rig["Cm_err_%"] = 100 * (rig["Cm_alpha"] / rig["Cm_alpha_seed"] - 1)
    rig.to_csv(out / "rigid_derivatives.csv", index=False)

    # ---- panel convergence
    conv = None
    if "conv_npanels" in raw:
        kc = raw["conv_k"]
        Qc = raw["conv_Qhh"]             # (levels, nk, nh, nh)
        nm = Qc.shape[-1] - 2
        i_tor = int(raw["target_modes"][list(raw["target_names"]).index("wing 1st torsion")])
        picks = {"wing 1st bending (e1)": 2, "wing torsion": 2 + i_tor, "aileron": nm,
                 "elevator": nm + 1}
        conv = pd.DataFrame({"mesh": raw["conv_levels"], "panels (half)": raw["conv_npanels"],
                             "max dx wing [m]": raw["conv_dx"], "CL_alpha": raw["conv_CLa"],
                             "Cm_alpha": raw["conv_Cma"]})
        conv.to_csv(out / "panel_convergence.csv", index=False)
        fig, axs = plt.subplots(1, 4, figsize=(14, 3.5))
        for ax, (lab, j) in zip(axs, picks.items(), strict=True):
            for il, lev in enumerate(raw["conv_levels"]):
                ax.plot(Qc[il, :, j, j].real, Qc[il, :, j, j].imag, "o-", label=str(lev))
            ax.set(title=f"Q({lab})", xlabel="Re", ylabel="Im")
        axs[0].legend()
        fig.tight_layout()
        fig.savefig(out / "panel_convergence.png", dpi=120)
        plt.close(fig)
        nums["conv_k"] = kc

    # ---- RFA fit errors
    k = m.fits["h"].k
    fe_df = pd.DataFrame({"k": k, "roger4_Qhh+loads": m.fits["h"].rel_error,
                          "minstate8_Qhh+loads": m_ms.fits["h"].rel_error,
                          "quasi_steady_Qhh+loads": m_qs.fits["h"].rel_error,
                          "roger_gust_wing": m.fits["g"][0].rel_error,
                          "roger_gust_htail": m.fits["g"][1].rel_error})
    fe_df.to_csv(out / "rfa_fit_errors.csv", index=False)
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in fe_df.columns[1:]:
        ax.semilogy(k, np.maximum(fe_df[c], 1e-6), "o-", label=c, ms=3)
    ax.set(xlabel="k = omega b / V", ylabel="|fit - Q|_F / max_k |Q|_F",
           title="RFA fit error, M 0.71")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "rfa_fit_errors.png", dpi=120)
    plt.close(fig)
    nums["rfa_max"] = {c: float(fe_df[c].max()) for c in fe_df.columns[1:]}

    # ---- gust responses
    g_rows = []
    for Lg in (18, 70, 220):
        ss = m.gust_response(Lg)
        fd = m.gust_response_frequency_domain(Lg)
        qs = m_qs.gust_response(Lg)
        ms = m_ms.gust_response(Lg)
        fig, axs = plt.subplots(1, 2, figsize=(11, 3.8))
        for ax, key in zip(axs, ("WRBM", "WRTM"), strict=True):
            ax.plot(fd.t, fd[key], "k-", lw=2, label="complete aerodynamics (FD, exact GAFs)")
            ax.plot(ss.t, ss[key], "r--", label=f"state space (Roger, {m.system.n} st.)")
            ax.plot(ms.t, ms[key], "g:", label=f"state space (min. state, {m_ms.system.n} st.)")
            ax.plot(qs.t, qs[key], "b-.", label="quasi-steady")
            ax.set(xlabel="t [s]", ylabel=f"{key} [N m]", title=f"{key}, L_g = {Lg} m")
        axs[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"gust_Lg{Lg}.png", dpi=120)
        plt.close(fig)
        row = {"L_g_m": Lg}
        for key in ("WRBM", "WRTM"):
            pfd = fd[key].abs().max()
            for lab, df in (("ss", ss), ("fd", fd), ("minstate", ms), ("qs", qs)):
                row[f"{key}_peak_{lab}"] = float(df[key].abs().max())
            row[f"{key}_ss_vs_fd_%"] = 100 * (row[f"{key}_peak_ss"] / pfd - 1)
            row[f"{key}_ms_vs_fd_%"] = 100 * (row[f"{key}_peak_minstate"] / pfd - 1)
            row[f"{key}_qs_vs_fd_%"] = 100 * (row[f"{key}_peak_qs"] / pfd - 1)
        for key in ("WRBM", "WRTM"):  # load recovery on the exact-GAF response (seed §2.7)
            for lab, col in (("fs", key), ("md", f"{key}_md"), ("ma", f"{key}_ma")):
                row[f"{key}_{lab}"] = float(fd[col].abs().max())
        row["WRBM_seed_approx"] = SEED_PEAK_WRBM[Lg]
        row["az_cg_peak"] = float(ss["az_cg"].abs().max())
        row["az_wing_tip_peak"] = float(ss["az_wing_tip"].abs().max())
        g_rows.append(row)
        ss.to_csv(out / f"gust_Lg{Lg}_state_space.csv", index=False, float_format="%.6g")
    gust = pd.DataFrame(g_rows)
    gust.to_csv(out / "gust_peaks.csv", index=False)

    # ---- flutter
    rho = 0.53
    V = np.arange(100.0, 400.1, 2.5)
    im = m.gafs.at_mach(0.71)
    b_ref = m.gafs.b_ref
    Qhh = m.gafs.Qhh[im][:, m.keep][:, :, m.keep]
    pk = pk_flutter(m.structure, k=m.gafs.k, Qhh=Qhh, velocities=V, rho=rho, b_ref=b_ref)
    # tracking-free check: every p-k-consistent root, by a scan of the reduced frequency
    V_scan = V[::4]
    scan = [(v, pk_matched_roots(m.structure, k=m.gafs.k, Qhh=Qhh, velocity=v, rho=rho,
                                 b_ref=b_ref)) for v in V_scan]
    scan_cross = []
    for (v0, r0), (v1, r1) in zip(scan[:-1], scan[1:], strict=True):
        z0 = -r0.real / np.abs(r0)
        z1 = -r1.real / np.abs(r1)
        for lam, z in zip(r1, z1, strict=True):
            j = int(np.argmin(np.abs(r0 - lam)))
            if z <= 0 < z0[j] and abs(r0[j] - lam) < 0.1 * abs(lam):
                scan_cross.append(v0 + (v1 - v0) * z0[j] / (z0[j] - z))
    ss_ev = []
    for v in V[::2]:
        ev = state_space_roots(m.structure, m.fits["h"], m.fits["g"], velocity=v, rho=rho,
                               b_ref=b_ref)
        ev = ev[(ev.imag > 2 * np.pi * 1.0) & (ev.imag < 2 * np.pi * 40)]
        ss_ev.append((v, ev))
    ss_variants = {"Roger 4 lags (default)": m}
    ss_variants["Roger 8 lags"] = aircraft(mach=0.71, q=1.282e4, aero="roger", n_lags=8)
    ss_variants["minimum state 8 lags"] = m_ms
    v_grid = np.arange(150.0, 400.1, 10.0)
    fl_rows = [{"method": "p-k, exact GAFs (tracked)", "V_flutter_m_s": pk.flutter_speed(),
                "f_Hz": pk.flutter_branch()[1] if pk.flutter_branch() else np.nan,
                "branch": pk.flutter_branch()[0] if pk.flutter_branch() else ""}]
    fl_rows.append({"method": "p-k k-scan, exact GAFs (no tracking, 10 m/s steps)",
                    "V_flutter_m_s": min(scan_cross) if scan_cross else np.inf,
                    "f_Hz": np.nan, "branch": ""})
    for lab, mv in ss_variants.items():
        vf, ff = state_space_flutter_speed(mv.structure, mv.fits["h"], mv.fits["g"], rho=rho,
                                           b_ref=b_ref, v_grid=v_grid)
        fl_rows.append({"method": f"state space, {lab} ({mv.system.n} states)",
                        "V_flutter_m_s": vf, "f_Hz": ff, "branch": ""})
    fl_sum = pd.DataFrame(fl_rows)
    fl_sum.to_csv(out / "flutter_summary.csv", index=False)
    fig, axs = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    for j, name in enumerate(pk.names):
        if np.nanmin(pk.freq_hz[:, j]) > 20:
            continue
        lw = 2.0 if name == (pk.flutter_branch() or ("",))[0] else 1.0
        axs[0].plot(V, pk.freq_hz[:, j], "-", lw=lw, label=name)
        axs[1].plot(V, -pk.damping[:, j], "-", lw=lw)
    for i, (v, r) in enumerate(scan):
        r = r[r.imag < 2 * np.pi * 20]
        kw = {"label": "p-k k-scan (no tracking)"} if i == 0 else {}
        axs[0].plot(np.full(len(r), v), r.imag / (2 * np.pi), "o", mfc="none", mec="b", ms=6,
                    **kw)
        axs[1].plot(np.full(len(r), v), r.real / np.abs(r), "o", mfc="none", mec="b", ms=6)
    for i, (v, ev) in enumerate(ss_ev):
        ev = ev[ev.imag < 2 * np.pi * 20]
        kw = {"label": f"state space, Roger 4 ({m.system.n} st.)"} if i == 0 else {}
        axs[0].plot(np.full(len(ev), v), ev.imag / (2 * np.pi), "k.", ms=3, **kw)
        axs[1].plot(np.full(len(ev), v), ev.real / np.abs(ev), "k.", ms=3)
    axs[0].set(ylabel="frequency [Hz]", ylim=(0, 20),
               title="p-k (lines, exact GAFs), k-scan (circles), RFA state space (dots);"
               " M 0.71, rho 0.53")
    axs[1].set(xlabel="V [m/s]", ylabel="Re(p)/|p|  (< 0 stable)", ylim=(-0.3, 0.05))
    axs[1].axhline(0, color="k", lw=0.8)
    axs[1].axvline(m.velocity, color="g", lw=0.8, ls="--")
    axs[0].legend(fontsize=6, ncol=4)
    fig.tight_layout()
    fig.savefig(out / "flutter_vg_vf.png", dpi=120)
    plt.close(fig)
    fl = pd.DataFrame({"V": V})
    for j, name in enumerate(pk.names):
        fl[f"f_{name}"] = pk.freq_hz[:, j]
        fl[f"zeta_{name}"] = pk.damping[:, j]
    fl.to_csv(out / "flutter_pk.csv", index=False)
    cross = flutter_crossings(V, pk.damping)
    nums["flutter_pk"] = min(cross) if cross else None
    nums["flutter_pk_all_crossings"] = sorted(cross)
    nums["flutter_pk_branch"] = pk.flutter_branch()
    nums["flutter_summary"] = fl_sum
    nums["flutter_range"] = (V[0], V[-1])
    nums["flutter_free_below"] = float(fl_sum["V_flutter_m_s"].min())
    nums["min_zeta_pk"] = float(np.nanmin(pk.damping))
    # sensitivity: the un-updated FE frequencies for the modal stiffness (and damping)
    if "freqs_fe_hz" in raw:
        st_fe = m.structure
        ne = len(raw["freqs_fe_hz"])
        w_fe = 2 * np.pi * np.asarray(raw["freqs_fe_hz"], float)
        K_fe, C_fe = st_fe.K.copy(), st_fe.C.copy()
        K_fe[2:2 + ne, 2:2 + ne] = np.diag(w_fe ** 2)
        C_fe[2:2 + ne, 2:2 + ne] = np.diag(2 * 0.015 * w_fe)
        pk_fe = pk_flutter(replace(st_fe, K=K_fe, C=C_fe), k=m.gafs.k, Qhh=Qhh,
                           velocities=V, rho=rho, b_ref=b_ref)
        nums["flutter_pk_fe"] = pk_fe.flutter_speed()
    ev_d = state_space_roots(m.structure, m.fits["h"], m.fits["g"], velocity=m.velocity,
                             rho=rho, b_ref=b_ref)
    nums["ss_max_real_design"] = float(ev_d.real.max())

    # ---- README
    lines = ["# Aircraft model (GRA-like regional transport) — results", "",
             "Generated by `python -m lmi_sof.models.aircraft.report` from the shipped DLM data "
             "(`lmi_sof/models/aircraft/data/gra_dlm.npz`, rebuilt by "
             "`python -m lmi_sof.models.aircraft.build_data`).", "",
             f"* Flight point: M 0.71, q = 1.282e4 Pa, V = {m.velocity:.1f} m/s, "
             f"rho = {m.rho:.3f} kg/m^3.",
             f"* States: design plant {m.n_states} (Roger 4 lags: {m.system.n} aeroelastic + "
             f"actuators, + {m.n_states - m.system.n} von Kármán/Padé); minimum-state (8 lags) "
             f"{m_ms.system.n}; quasi-steady {m_qs.system.n}.",
             f"* Default `aircraft()` (Roger, 4 lags): design plant "
             f"{nums['n_states_plant_default']} states.",
             f"* Model build time from the npz: {nums['build_s']:.2f} s (Roger), "
             f"{nums['build_s_default']:.2f} s (default, first call incl. loading).", "",
             "## Modal frequencies vs seed Table 2.2 (`modal_frequencies.png`)", "",
             _md(modal, ".4g"), "",
             f"Max |error| {nums['max_freq_err_%']:.2f} %. All modes up to 40 Hz: `all_modes.csv`.",
             "", "## Rigid derivatives vs seed Table 2.4 (`rigid_derivatives.csv`)", "",
             "Normalisation: half-model force / (q S_ref), S_ref = full wing area 121.5 m², "
             "c_ref = 3.109 m (from SM = -Cm/CL c_ref of Table 2.4); the cg is placed so the "
             "static margin at M 0.71 is the seed's 2.350 m. Hinge moments: Q_dd(k=0)/(S_ref "
             "c_ref) per rad (the seed's normalisation is unknown).", "",
             _md(rig[["mach", "CL_alpha", "CL_alpha_seed", "CL_err_%", "Cm_alpha",
                      "Cm_alpha_seed", "Cm_err_%", "SM_m", "SM_m_seed", "CH_aileron",
                      "CH_elevator"]]), ""]
    if conv is not None:
        lines += ["## Panel convergence (`panel_convergence.png`, M 0.71)", "", _md(conv), ""]
    lines += ["## RFA fit errors (`rfa_fit_errors.png`, `rfa_fit_errors.csv`)", "",
              "Max over k of ||fit − Q||_F / max_k ||Q||_F: " + ", ".join(
                  f"{c} {100 * v:.1f} %" for c, v in nums["rfa_max"].items()), "",
              "## 1−cos gusts, 1 m/s (`gust_Lg*.png`, `gust_peaks.csv`)", "",
              _md(gust[["L_g_m", "WRBM_peak_fd", "WRBM_peak_ss", "WRBM_ss_vs_fd_%",
                        "WRBM_ms_vs_fd_%", "WRBM_peak_qs", "WRBM_qs_vs_fd_%", "WRBM_seed_approx",
                        "WRTM_peak_fd", "WRTM_peak_ss", "WRTM_ss_vs_fd_%", "WRTM_qs_vs_fd_%"]],
                  ".4g"), "",
              "Load recovery, peaks of the exact-GAF response (N·m): force summation (fs), mode "
              "displacement (md) and mode acceleration (ma), all retained modes:", "",
              _md(gust[["L_g_m", "WRBM_fs", "WRBM_md", "WRBM_ma", "WRTM_fs", "WRTM_md",
                        "WRTM_ma"]], ".4g"), "",
              "## Flutter (`flutter_vg_vf.png`, `flutter_pk.csv`, `flutter_summary.csv`)", "",
              f"M 0.71 fixed (non-matched), rho 0.53 kg/m^3, V = {V[0]:.0f}–{V[-1]:.0f} m/s "
              "(seed §2.5). Flutter speeds by method:", "",
              _md(fl_sum, ".4g"), "",
              "* p-k (exact GAFs): zero-damping crossings at "
              + ", ".join(f"{c:.1f}" for c in nums["flutter_pk_all_crossings"])
              + " m/s; the first is the "
              + (f"{nums['flutter_pk_branch'][0]} branch (HT + fuselage bending, 9.34 Hz in "
                 f"vacuo) at {nums['flutter_pk_branch'][1]:.2f} Hz" if nums["flutter_pk_branch"]
                 else "none")
              + "; the later one is the ~5 Hz e2 (wing + fuselage bending) branch.",
              f"* Sensitivity to the modal update: p-k with the un-updated FE frequencies "
              f"(before setting each modal stiffness to Table 2.2) gives "
              f"{nums['flutter_pk_fe']:.1f} m/s, so the model updating does not drive it.",
              f"* RFA state space at the design speed {m.velocity:.1f} m/s (rho 0.53): "
              f"max Re(eig) = {nums['ss_max_real_design']:.3g} 1/s (stable).",
              f"* **Flutter-free range** (lowest of all methods above): V < "
              f"{nums['flutter_free_below']:.0f} m/s at rho 0.53, i.e. "
              f"{nums['flutter_free_below'] / m.velocity:.2f} x the design speed. "
              "This model therefore has a horizontal-tail flutter mechanism that the seed does "
              "not report (seed: no flutter up to 300 m/s); see the open point below.", "",
              "Resolved discrepancy (previous report: p-k 347.6 m/s vs state space ~270 m/s). "
              "The p-k side was wrong: the branches were started at 100 m/s from the in-vacuo "
              "frequencies and picked the nearest root. At 100 m/s the HT mode e3 (9.34 Hz in "
              "vacuo) is already at 9.36 Hz with 6.4 % damping, so the nearest root to 9.34i Hz "
              "was the aerodynamically uncoupled wing in-plane mode e4 (9.66 Hz, 1.5 %): two "
              "branches sat on e4 and the e3 root that flutters at ~11.4 Hz was never tracked. "
              "Now the branches are continued from 5 m/s with a mode-shape (MAC) criterion, "
              "and a tracking-free scan of the reduced frequency (`pk_matched_roots`, circles in "
              "the figure) finds the same roots; the RFA state space (dots) follows them. The "
              "state-space values with 4/8 Roger lags and minimum state bracket the p-k value "
              "within a few per cent (the remaining spread is RFA error). The old state-space "
              "figure of 270 m/s was the first unstable point of a 10 m/s grid.", "",
              f"Open point: the HT flutter at {nums['flutter_pk']:.0f} m/s is a property of "
              "this beam-stick/DLM "
              "model (the HT-bending root e3, with e5/e7 participation, rising to ~11.4 Hz "
              "and losing its aerodynamic damping), not an artefact of "
              "the methods; it is not in the seed. Not investigated further: the HT mode "
              "shapes/mass and HT-fuselage coupling of the stick model against the seed's FE "
              "model.", ""]
    (out / "README.md").write_text("\n".join(lines))
    return nums


def main(argv=None) -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/aircraft"))
    a = ap.parse_args(argv)
    nums = write_report(a.out)
    for k, v in nums.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
