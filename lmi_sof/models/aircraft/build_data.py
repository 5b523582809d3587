"""Rebuild the shipped aircraft data: ``python -m lmi_sof.models.aircraft.build_data``.

Steps (seed chapter 2): VLM neutral point -> cg from the static margin of Table 2.4 -> beam
model tuned to Table 2.2 -> modes -> panelaero DLM (full span, folded) at Mach 0.5, 0.6, 0.71,
0.8 and 20 reduced frequencies 0..3 -> generalized forces, gust columns per receiving zone and
load rows -> panel-convergence study (three meshes, M 0.71). Writes
``lmi_sof/models/aircraft/data/gra_dlm.npz`` (a few hundred kB). Takes a few minutes on two
cores (the DLM dominates); ``--retune`` also re-runs the stiffness least squares.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .aero import MESH_LEVELS, build_mesh, rigid_derivatives, steady_qjj, symmetric_qjj
from .coupling import GustZones, load_rows, panel_shapes, project_gafs, structural_outputs
from .geometry import GRA
from .structure import (
    TARGETS_HZ,
    MassBudget,
    Stiffness,
    assign_targets,
    build_beam_model,
    modal_analysis,
    tune_stiffness,
)

DATA_FILE = Path(__file__).with_name("data") / "gra_dlm.npz"
MACHS = (0.5, 0.6, 0.71, 0.8)
K_RED = np.array([0.0, 0.001, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.85, 1.0,
                  1.2, 1.4, 1.7, 2.0, 2.5, 3.0])
F_MAX_HZ = 40.0

#: Result of the least-squares tuning (``tune_stiffness`` from an engineering start, cg from the
#: static margin); kept here so a rebuild without --retune is deterministic. FE-level errors
#: left by it (-6.2 % on the 1st wing bending, +7.9 % on the torsion-dominated mode, <= 2.3 %
#: elsewhere) are removed by the modal-stiffness update in :func:`build`.
TUNED_STIFFNESS = Stiffness(ei_wing=1.118448e9, n_wing=3.995489, gj_wing=2.795210e9,
                            ei_wing_inplane=6.925928e9, ei_fus_fwd=2.773760e9,
                            ei_fus_aft=1.843010e9, ei_ht=2.005072e7, gj_ht=3.776877e6)
TUNED_MASSES = MassBudget(fuel=4275.976, engine_offset=(-1.960013, 0.0, -0.5), fuel_eta=0.85)


def cached_qjj(mesh, mach: float, k: np.ndarray, b: float, cache: Path | None) -> np.ndarray:
    """:func:`symmetric_qjj`, optionally memoised on disk (the AICs do not depend on the modes,
    so re-tuning the structure only re-projects)."""
    if cache is None:
        return symmetric_qjj(mesh, mach, k, b)
    cache.mkdir(parents=True, exist_ok=True)
    key = f"qjj_{mesh.level}_{mesh.n}_M{mach:.3f}_k{len(k)}_{float(np.sum(k)):.4f}.npy"
    f = cache / key
    if f.exists():
        return np.load(f)
    Q = symmetric_qjj(mesh, mach, k, b)
    np.save(f, Q)
    return Q


def build(*, retune: bool = False, out: Path = DATA_FILE, convergence: bool = True,
          verbose: bool = True, cache: Path | None = None, modal_update: bool = True) -> Path:
    """Compute everything and write the npz; returns its path."""
    t0 = time.perf_counter()

    def log(msg):
        if verbose:
            print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)

    layout = GRA
    b = layout.b_ref
    mesh = build_mesh("medium")
    rd = rigid_derivatives(mesh, 0.71)
    x_cg = rd.x_np - layout.static_margin
    log(f"neutral point x = {rd.x_np:.3f} m, cg x = {x_cg:.3f} m")
    if retune:
        ts = tune_stiffness(x_cg=x_cg, start=TUNED_STIFFNESS, masses=TUNED_MASSES)
        stiff, masses = ts.stiffness, ts.masses
        log(f"tuned stiffness: {stiff}, fuel {masses.fuel:.0f} kg")
    else:
        stiff, masses = TUNED_STIFFNESS, TUNED_MASSES
    beam = build_beam_model(stiff, x_cg=x_cg, masses=masses)
    modal = modal_analysis(beam, f_max=F_MAX_HZ)
    assign = assign_targets(modal.freqs_hz, modal.energy)
    for name, i in assign.items():
        f = modal.freqs_hz[i]
        log(f"  {name:28s} target {TARGETS_HZ[name]:7.3f} Hz  FE {f:7.3f} Hz "
            f"({100 * (f / TARGETS_HZ[name] - 1):+5.2f} %)  [{modal.labels[i]}]")
    # Modal-space update: the paired modes get the Table 2.2 frequency exactly (a diagonal
    # correction of the generalized stiffness; mode shapes unchanged). Others keep the FE value.
    f_fe = modal.freqs_hz.copy()
    f_new = f_fe.copy()
    if modal_update:
        for name, i in assign.items():
            f_new[i] = TARGETS_HZ[name]
    order = np.argsort(f_new)
    modal.phi = np.column_stack([modal.phi[:, :2], modal.phi[:, 2:][:, order]])
    modal.freqs_hz, f_fe = f_new[order], f_fe[order]
    modal.energy = modal.energy[order]
    modal.labels = [modal.labels[i] for i in order]
    assign = {name: int(np.flatnonzero(order == i)[0]) for name, i in assign.items()}
    so = structural_outputs(beam, modal)
    # keep the mode-displacement loads consistent with the updated modal stiffness
    so.mode_displacement[:, 2:] *= (f_new[order] / f_fe) ** 2
    Zl, Zj, Sj = panel_shapes(beam, modal, mesh)
    R = load_rows(mesh, beam)
    zones = GustZones()
    out_Q = {key: [] for key in ("Qhh", "Qhg", "QLh", "QLg")}
    rigid = []
    for M in MACHS:
        Qs = cached_qjj(mesh, M, K_RED, b, cache)
        for key, val in zip(out_Q, project_gafs(Qs, K_RED, b, mesh, Zl, Zj, Sj, R, zones),
                            strict=True):
            out_Q[key].append(val)
        r = rigid_derivatives(mesh, M, x_cg=x_cg, Q=Qs[0].real)
        nm = modal.phi.shape[1]
        # hinge moments per unit deflection, over q S_ref c_ref (normalisation stated)
        cha = Qs.shape and out_Q["Qhh"][-1][0, nm, nm].real / (layout.s_ref * layout.c_ref)
        che = out_Q["Qhh"][-1][0, nm + 1, nm + 1].real / (layout.s_ref * layout.c_ref)
        rigid.append([M, r.CL_alpha, r.Cm_alpha, r.static_margin, cha, che])
        log(f"Mach {M}: DLM done; CL_alpha {r.CL_alpha:.3f} Cm_alpha {r.Cm_alpha:.3f} "
            f"SM {r.static_margin:.3f} m")
    data = {key: np.array(v) for key, v in out_Q.items()}
    conv = {}
    if convergence:
        kc = np.array([0.0, 0.1, 0.5, 1.0, 2.0])
        rows = []
        for level in MESH_LEVELS:
            m = build_mesh(level)
            zl, zj, sj = panel_shapes(beam, modal, m)
            Qs = cached_qjj(m, 0.71, kc, b, cache)
            Qhh = project_gafs(Qs, kc, b, m, zl, zj, sj, load_rows(m, beam), zones)[0]
            r = rigid_derivatives(m, 0.71, x_cg=x_cg, Q=steady_qjj(m, 0.71))
            dx = float(np.max(np.diff(m.corners[m.surface == "wing"][:, [0, 1], 0], axis=1)))
            rows.append((m.n, dx, r.CL_alpha, r.Cm_alpha, Qhh))
            log(f"convergence mesh {level}: {m.n} panels, CL_alpha {r.CL_alpha:.4f}")
        conv = {"conv_levels": np.array(list(MESH_LEVELS)),
                "conv_npanels": np.array([r[0] for r in rows]),
                "conv_dx": np.array([r[1] for r in rows]),
                "conv_CLa": np.array([r[2] for r in rows]),
                "conv_Cma": np.array([r[3] for r in rows]),
                "conv_k": kc, "conv_Qhh": np.array([r[4] for r in rows])}
    out.parent.mkdir(parents=True, exist_ok=True)
    labels = np.array(modal.labels)
    np.savez_compressed(
        out, mach=np.array(MACHS), k=K_RED, b_ref=b, x_cg=x_cg, x_np=rd.x_np,
        zone_names=np.array(zones.names), zone_x_ref=np.array(zones.x_ref), zone_x0=zones.x0,
        freqs_hz=modal.freqs_hz, freqs_fe_hz=f_fe, mode_labels=labels, energy=modal.energy,
        target_names=np.array(list(assign)), target_modes=np.array(list(assign.values())),
        acc=so.acc, pitch=so.pitch, inertial=so.inertial, mode_displacement=so.mode_displacement,
        sensor_names=np.array(so.sensor_names), rigid=np.array(rigid),
        stiffness=np.array(list(asdict(stiff).values()), float),
        masses=np.array([masses.fuel, masses.engine_offset[0], masses.fuel_eta]),
        n_panels=mesh.n, **data, **conv)
    log(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return out


def main(argv=None) -> None:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--retune", action="store_true", help="re-run the stiffness tuning")
    ap.add_argument("--no-convergence", action="store_true", help="skip the mesh study")
    ap.add_argument("--out", type=Path, default=DATA_FILE)
    ap.add_argument("--cache", type=Path, default=None,
                    help="directory to memoise the panel AICs in (not shipped)")
    a = ap.parse_args(argv)
    build(retune=a.retune, out=a.out, convergence=not a.no_convergence, cache=a.cache)


if __name__ == "__main__":
    main()
