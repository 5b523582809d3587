"""Write the aircraft-model report: ``python -m lmi_sof.models.gra.report``.

Produces ``results/aircraft/``: tables (CSV + Markdown) and PNG figures for the modal
frequencies against seed Table 2.2, rigid derivatives against Table 2.4, the panel-convergence
study, the RFA fit errors, the 1-cos gust responses (state space vs exact frequency domain vs
quasi-steady) for L_g = 18, 70, 220 m, and the flutter V-g / V-f diagrams.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .flutter import flutter_crossings, pk_flutter  # noqa: E402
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
    Qhh = m.gafs.Qhh[im][:, m.keep][:, :, m.keep]
    pk = pk_flutter(m.structure, k=m.gafs.k, Qhh=Qhh, velocities=V, rho=rho,
                    b_ref=m.gafs.b_ref)
    ss_ev = []
    for v in V[::4]:
        mv = aircraft(mach=0.71, q=0.5 * rho * v ** 2, speed_of_sound=v / 0.71, aero="roger")
        ev = np.linalg.eigvals(mv.system.A)
        ev = ev[(ev.imag > 2 * np.pi * 1.0) & (ev.imag < 2 * np.pi * 40)]
        ss_ev.append((v, ev))
    fig, axs = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for j, name in enumerate(pk.names):
        axs[0].plot(V, pk.freq_hz[:, j], "-", label=name)
        axs[1].plot(V, -pk.damping[:, j], "-")
    for v, ev in ss_ev:
        axs[0].plot(np.full(len(ev), v), ev.imag / (2 * np.pi), "k.", ms=3)
        axs[1].plot(np.full(len(ev), v), ev.real / np.abs(ev), "k.", ms=3)
    axs[0].set(ylabel="frequency [Hz]", title="p-k (lines, exact GAFs) vs RFA state space (dots);"
               " M 0.71, rho 0.53")
    axs[1].set(xlabel="V [m/s]", ylabel="Re(p)/|p|  (< 0 stable)", ylim=(-0.3, 0.05))
    axs[1].axhline(0, color="k", lw=0.8)
    axs[0].legend(fontsize=6, ncol=3)
    fig.tight_layout()
    fig.savefig(out / "flutter_vg_vf.png", dpi=120)
    plt.close(fig)
    fl = pd.DataFrame({"V": V})
    for j, name in enumerate(pk.names):
        fl[f"f_{name}"] = pk.freq_hz[:, j]
        fl[f"zeta_{name}"] = pk.damping[:, j]
    fl.to_csv(out / "flutter_pk.csv", index=False)
    cross = flutter_crossings(V, pk.damping)
    ss_unstable = [v for v, ev in ss_ev if ev.size and ev.real.max() > 0]
    nums["flutter_pk"] = min(cross) if cross else None
    nums["flutter_ss_first_unstable"] = min(ss_unstable) if ss_unstable else None
    nums["flutter_range"] = (V[0], V[-1])
    nums["min_zeta_pk"] = float(np.nanmin(pk.damping))

    # ---- README
    lines = ["# Aircraft model (GRA-like regional transport) — results", "",
             "Generated by `python -m lmi_sof.models.gra.report` from the shipped DLM data "
             "(`lmi_sof/models/gra/data/gra_dlm.npz`, rebuilt by "
             "`python -m lmi_sof.models.gra.build_data`).", "",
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
              "## Flutter (`flutter_vg_vf.png`, `flutter_pk.csv`)", "",
              f"p-k on the exact interpolated GAFs, M 0.71 fixed, rho 0.53, V = {V[0]:.0f}–"
              f"{V[-1]:.0f} m/s: " + (f"first zero-damping crossing at V = "
                                      f"{nums['flutter_pk']:.1f} m/s."
                                      if nums["flutter_pk"] else
                                      f"no crossing: flutter-free over the whole range "
                                      f"(least damping ratio {nums['min_zeta_pk']:.4f})."),
              "RFA state space: " + (f"first unstable at V = {nums['flutter_ss_first_unstable']}"
                                     " m/s." if nums["flutter_ss_first_unstable"] else
                                     "stable over the whole range."), "",
              "Open point (not resolved): the RFA state space goes unstable first through an "
              "~11.4 Hz root built from e3/e5/e7 (HT and fuselage/wing bending), which the p-k "
              "tracking of the exact GAFs does not reproduce (there the e7 branch drops in "
              "frequency and is heavily damped; the only p-k crossing is the ~5 Hz e2 root). "
              "The conservative flutter-free range is therefore the state-space one: below "
              "about 265 m/s (1.2 x the design speed 219.9 m/s) at rho 0.53. The seed reports "
              "no flutter up to 300 m/s.", ""]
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
