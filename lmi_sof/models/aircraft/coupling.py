"""Beam-to-panel splines, generalized aerodynamic forces and structural output rows.

The spline is a rigid chordwise arm on each beam station: ``z = w(s) - theta_y(s) (x - x_ea(s))``
with ``w`` Hermite-interpolated along the beam (using the bending rotation) and ``theta_y``
linearly; the downwash slope is ``dz/dx = -theta_y``. Control surfaces are rigid rotations
about their hinge line, ``z = -(x - x_h) delta`` (positive delta = trailing edge down).

All generalized forces are per unit dynamic pressure; gust columns per unit ``w_g / V``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .aero import PanelMesh
from .errors import MachOutOfRangeError
from .geometry import GRA, Layout
from .structure import BeamModel, ModalModel

__all__ = ["GustZones", "point_rows", "panel_shapes", "GAFSet", "project_gafs",
           "StructuralOutputs", "structural_outputs", "LoadStation", "load_stations",
           "station_inertial_rows", "BASE_LOAD_NAMES"]

#: The first load rows of :func:`load_rows` (the wing-root cut, lift and moment about the cg)
BASE_LOAD_NAMES = ("WRBM", "WRTM", "LIFT", "MCG", "WRSF")


@dataclass(frozen=True)
class LoadStation:
    """A cut through the structure where internal loads are recovered by force summation.

    The internal load is the resultant of the aerodynamic and inertia forces on the part
    *beyond* the cut (outboard of a wing or HT cut, aft of an aft fuselage cut, ahead of a
    forward one) about the cut point.

    Attributes
    ----------
    name : str
        Stem of the output names: ``<name>_BM`` (bending), ``<name>_TM`` (torsion), ``<name>_SF``
        (vertical shear).
    component : {"wing", "htail", "fuselage"}
    position : float
        Span station y (wing, HT) or fuselage station x (m).
    point : (3,) tuple
        The cut point (on the elastic axis of the wing / HT, on the fuselage beam).
    side : {"outboard", "aft", "forward"}
    scale : float
        Factor to whole-aircraft loads (2 for the fuselage of the half model, 1 per wing / HT
        side).
    """

    name: str
    component: str
    position: float
    point: tuple
    side: str
    scale: float = 1.0
    inclusive: bool = False

    def beyond(self, p: np.ndarray) -> np.ndarray:
        """Which of the points ``p`` (n, 3) lie on the loaded side of the cut (a point on an
        ``inclusive`` cut does: the cut is just inboard of a beam node)."""
        p = np.atleast_2d(p)
        if self.side == "outboard":
            if self.inclusive:
                return p[:, 1] >= self.position - 1e-9
            return p[:, 1] > self.position + 1e-9
        if self.side == "aft":
            return p[:, 0] > self.position
        return p[:, 0] < self.position


@dataclass(frozen=True)
class GustZones:
    """Gust split by receiving surface (thesis §2.2.2), each with its own reference.

    ``x0`` is the gust reference (wing-root leading edge): the gust front is there at t = 0.
    Zone ``z`` is referenced to ``x_ref[z]``, i.e. it is delayed by ``(x_ref[z] - x0) / V``.
    """

    names: tuple[str, ...] = ("wing", "htail")
    x_ref: tuple[float, ...] = (GRA.wing.x_le_root, GRA.htail.x_le_root)
    x0: float = GRA.wing.x_le_root


def _hermite(t, h):
    return np.array([1 - 3 * t ** 2 + 2 * t ** 3, h * (t - 2 * t ** 2 + t ** 3),
                     3 * t ** 2 - 2 * t ** 3, h * (-t ** 2 + t ** 3)])


def point_rows(beam: BeamModel, chain: str, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows mapping the full DOF vector to ``z`` and ``theta_y`` at points attached to a chain.

    Parameters
    ----------
    beam : BeamModel
    chain : {"wing", "htail", "fuselage"}
    pts : (np, 3) points; wing/HT points attach by y, fuselage points by x.

    Returns
    -------
    Hz, Hth : (np, 6 nn) arrays
    """
    ids = beam.chains[chain]
    X = beam.nodes[ids]
    axis = 0 if chain == "fuselage" else 1
    s_nodes = X[:, axis]
    Hz = np.zeros((len(pts), beam.n_full))
    Ht = np.zeros_like(Hz)
    for r, p in enumerate(np.atleast_2d(pts)):
        s = float(np.clip(p[axis], s_nodes[0], s_nodes[-1]))
        j = int(np.clip(np.searchsorted(s_nodes, s) - 1, 0, len(ids) - 2))
        a, b = ids[j], ids[j + 1]
        h = s_nodes[j + 1] - s_nodes[j]
        t = (s - s_nodes[j]) / h
        H = _hermite(t, h)
        if chain == "fuselage":
            # along x: dw/dx = -theta_y
            rot, sg = 4, -1.0
        else:
            # along y: dw/dy = theta_x
            rot, sg = 3, 1.0
        Hz[r, 6 * a + 2] += H[0]
        Hz[r, 6 * a + rot] += sg * H[1]
        Hz[r, 6 * b + 2] += H[2]
        Hz[r, 6 * b + rot] += sg * H[3]
        Ht[r, 6 * a + 4] += 1 - t
        Ht[r, 6 * b + 4] += t
        if chain != "fuselage":
            x_ea = (1 - t) * beam.nodes[a, 0] + t * beam.nodes[b, 0]
            Hz[r] -= (p[0] - x_ea) * Ht[r]
    return Hz, Ht


def panel_shapes(beam: BeamModel, modal: ModalModel, mesh: PanelMesh):
    """Displacements of the generalized coordinates ``h = [modes, aileron, elevator]`` on panels.

    Returns
    -------
    Zl : (n, nh) normal displacement at the 1/4-chord (force) points
    Zj : (n, nh) normal displacement at the 3/4-chord (control) points
    Sj : (n, nh) slope dz/dx at the control points
    """
    phi = beam.expand(modal.phi)
    g = mesh.grid
    n = mesh.n
    nm = phi.shape[1]
    Zl, Zj, Sj = np.zeros((n, nm + 2)), np.zeros((n, nm + 2)), np.zeros((n, nm + 2))
    for surf in ("wing", "htail"):
        sel = np.flatnonzero(mesh.surface == surf)
        Hl, _ = point_rows(beam, surf, g["offset_l"][sel])
        Hj, Htj = point_rows(beam, surf, g["offset_j"][sel])
        Zl[sel, :nm] = Hl @ phi
        Zj[sel, :nm] = Hj @ phi
        Sj[sel, :nm] = -(Htj @ phi)
    for c, name in enumerate(("aileron", "elevator")):
        sel = mesh.control == name
        Zl[sel, nm + c] = -(g["offset_l"][sel, 0] - mesh.x_hinge[sel])
        Zj[sel, nm + c] = -(g["offset_j"][sel, 0] - mesh.x_hinge[sel])
        Sj[sel, nm + c] = -1.0
    return Zl, Zj, Sj


@dataclass
class GAFSet:
    """Generalized aerodynamic forces on a (Mach, k) grid, per unit q (gust: per unit w_g/V).

    Attributes
    ----------
    mach, k : grids (k is the Nastran reduced frequency with ``b = c_ref / 2``)
    Qhh : (nM, nk, nh, nh)
    Qhg : (nM, nk, nh, nz) gust per receiving zone, each referenced to its own x_ref
    QLh, QLg : (nM, nk, nL, nh), (nM, nk, nL, nz) aerodynamic parts of the load rows
    load_names : names of the load rows (WRBM, WRTM, lift, pitching moment about the cg,
        outboard shear force at the root station)
    """

    mach: np.ndarray
    k: np.ndarray
    Qhh: np.ndarray
    Qhg: np.ndarray
    QLh: np.ndarray
    QLg: np.ndarray
    b_ref: float
    zones: GustZones
    load_names: tuple[str, ...] = ("WRBM", "WRTM", "LIFT", "MCG", "WRSF")

    def at_mach(self, mach: float) -> int:
        """Index of ``mach`` in the computed set.

        Raises
        ------
        MachOutOfRangeError
            ``mach`` is not one of the computed Mach numbers.
        """
        i = int(np.argmin(np.abs(self.mach - mach)))
        if abs(self.mach[i] - mach) > 1e-6:
            computed = [float(x) for x in np.round(self.mach, 3)]
            raise MachOutOfRangeError(
                f"Mach {mach} is not in the computed set {computed}; "
                "rebuild the DLM data with python -m comparisons.models.build_aircraft_data")
        return i


def load_stations(beam: BeamModel, layout: Layout = GRA) -> tuple[LoadStation, ...]:
    """The load stations of the regional aircraft beyond the wing root (which is
    :data:`BASE_LOAD_NAMES`' WRBM/WRTM/WRSF).

    * wing: a cut just inboard of every beam node outboard of the root station, tip excluded
      (``W<y>``, e.g. ``W04.35`` at y = 4.35 m), about the elastic axis there;
    * HT root (``HTR``): all of the HT outboard of the fuselage, about the HT elastic axis at
      the root;
    * fuselage: forward cuts at 6.25 and 11.25 m (the nose section ahead) and aft cuts at
      20.75, 25.75, 30.75 and 36.0 m (everything aft: rear fuselage, fin, HT) (``F<x>``),
      whole-aircraft values (twice the half model's).
    """
    w, h = layout.wing, layout.htail
    out = []
    ys = sorted({float(beam.nodes[i, 1]) for i in beam.chains["wing"]})
    for y in ys:
        if layout.y_root_station + 1e-9 < y < w.semispan - 1e-9:
            out.append(LoadStation(f"W{y:05.2f}", "wing", y, (float(w.x_ea(y)), y, 0.0),
                                   "outboard", inclusive=True))
    out.append(LoadStation("HTR", "htail", 0.0, (float(h.x_ea(0.0)), 0.0, h.z), "outboard"))
    for x in (6.25, 11.25):
        out.append(LoadStation(f"F{x:05.2f}", "fuselage", x, (x, 0.0, 0.0), "forward", 2.0))
    for x in (20.75, 25.75, 30.75, 36.0):
        out.append(LoadStation(f"F{x:05.2f}", "fuselage", x, (x, 0.0, 0.0), "aft", 2.0))
    return tuple(out)


def load_rows(mesh: PanelMesh, beam: BeamModel, layout: Layout = GRA,
              stations: tuple[LoadStation, ...] = ()) -> np.ndarray:
    """Lever-arm rows turning panel normal forces into WRBM, WRTM, lift, M_cg and WRSF, then
    bending, torsion and shear at every station of ``stations``.

    WRBM and WRTM are the moments of the wing panels outboard of the root station
    ``layout.y_root_station`` about the x axis through that station and about the y axis
    through the elastic axis there (``layout.wing.x_ea``); WRSF is their vertical shear, so
    the torsion about an axis ``dx`` further aft is ``WRTM + dx * WRSF``. A station's rows
    (bending ``sum (y - y_c) F``, torsion ``-sum (x - x_c) F``, shear ``sum F`` of the panels
    beyond the cut; for a fuselage cut the "bending" row is the pitching moment
    ``-sum (x - x_c) F`` and the torsion row is zero) are in whole-aircraft units (scaled).
    """
    g = mesh.grid
    x, y = g["offset_l"][:, 0], g["offset_l"][:, 1]
    yr = layout.y_root_station
    xc = float(layout.wing.x_ea(yr))
    out = (mesh.surface == "wing") & (y > yr)
    R = [np.where(out, y - yr, 0.0), np.where(out, -(x - xc), 0.0),
         np.ones(mesh.n), -(x - beam.x_cg), np.where(out, 1.0, 0.0)]
    for st in stations:
        on = st.beyond(g["offset_l"])
        if st.component != "fuselage":
            on &= mesh.surface == st.component
        c = st.point
        if st.component == "fuselage":
            bm, tm = -(x - c[0]), np.zeros(mesh.n)
        else:
            bm, tm = y - c[1], -(x - c[0])
        R += [st.scale * np.where(on, bm, 0.0), st.scale * np.where(on, tm, 0.0),
              st.scale * np.where(on, 1.0, 0.0)]
    return np.vstack(R)


def project_gafs(Qsym: np.ndarray, k: np.ndarray, b_ref: float, mesh: PanelMesh,
                 Zl: np.ndarray, Zj: np.ndarray, Sj: np.ndarray, R: np.ndarray,
                 zones: GustZones) -> tuple[np.ndarray, ...]:
    """Generalized forces at one Mach number from the symmetric AICs ``Qsym`` (nk, n, n).

    Returns ``Qhh (nk, nh, nh), Qhg (nk, nh, nz), QLh (nk, nL, nh), QLg (nk, nL, nz)``.
    """
    g = mesh.grid
    an = g["A"] * g["N"][:, 2]
    xj = g["offset_j"][:, 0]
    masks = [mesh.surface == z for z in zones.names]
    nk = len(k)
    nh, nz, nL = Zl.shape[1], len(zones.names), R.shape[0]
    Qhh = np.zeros((nk, nh, nh), complex)
    Qhg = np.zeros((nk, nh, nz), complex)
    QLh = np.zeros((nk, nL, nh), complex)
    QLg = np.zeros((nk, nL, nz), complex)
    for i, kk in enumerate(k):
        W = -Sj - 1j * (kk / b_ref) * Zj
        F = an[:, None] * (Qsym[i] @ W)
        Qhh[i] = Zl.T @ F
        QLh[i] = R @ F
        wg = g["N"][:, 2] * np.exp(-1j * (kk / b_ref) * (xj - zones.x0))
        Fg = an * (Qsym[i] @ wg)
        for z, (m, xr) in enumerate(zip(masks, zones.x_ref, strict=True)):
            rephase = np.exp(1j * (kk / b_ref) * (xr - zones.x0))
            Qhg[i, :, z] = Zl.T @ np.where(m, Fg, 0) * rephase
            QLg[i, :, z] = R @ np.where(m, Fg, 0) * rephase
    return Qhh, Qhg, QLh, QLg


@dataclass
class StructuralOutputs:
    """Rows of the structural (non-aerodynamic) outputs in modal coordinates (nm = 2 + ne).

    Attributes
    ----------
    sensor_names : accelerometer names
    acc : (ns, nm) vertical displacement rows at the sensors (apply to modal accelerations)
    pitch : (1, nm) theta_y at the cg (apply to modal velocities for the pitch rate)
    inertial : (2, nm) WRBM/WRTM of the outboard inertia forces per unit modal acceleration
        (enters as ``-inertial @ eta_ddot``)
    mode_displacement : (2, nm) WRBM/WRTM by the mode-displacement method (per unit eta)
    inertial_shear : (1, nm) outboard vertical inertia force per unit modal acceleration
    """

    sensor_names: tuple[str, ...]
    acc: np.ndarray
    pitch: np.ndarray
    inertial: np.ndarray
    mode_displacement: np.ndarray
    inertial_shear: np.ndarray | None = None


def sensor_points(beam: BeamModel, layout: Layout = GRA) -> dict[str, tuple[str, np.ndarray]]:
    """Accelerometer stations: wing tip and mid-wing on the elastic axis, fuselage nose/cg/tail."""
    w = layout.wing
    s = w.semispan
    return {
        "az_wing_tip": ("wing", np.array([float(w.x_ea(s)), s, 0.0])),
        "az_mid_wing": ("wing", np.array([float(w.x_ea(s / 2)), s / 2, 0.0])),
        "az_nose": ("fuselage", np.array([1.0, 0.0, 0.0])),
        "az_cg": ("fuselage", np.array([beam.x_cg, 0.0, 0.0])),
        "az_tail": ("fuselage", np.array([layout.fuselage_length - 1.0, 0.0, 0.0])),
    }


def station_inertial_rows(beam: BeamModel, modal: ModalModel,
                          stations: tuple[LoadStation, ...]) -> np.ndarray:
    """Bending, torsion and shear of the inertia forces beyond each station per unit modal
    acceleration (they enter as ``-rows @ eta_ddot``), (3 n_stations, nm), the same
    conventions and scale as :func:`load_rows`."""
    phi = beam.expand(modal.phi)
    rows = []
    comp_nodes = {c: set(ids) for c, ids in beam.chains.items()}
    for st in stations:
        if st.component == "fuselage":
            ids = [i for i in range(len(beam.nodes)) if st.beyond(beam.nodes[i:i + 1])[0]]
        else:
            ids = [i for i in comp_nodes[st.component]
                   if st.beyond(beam.nodes[i:i + 1])[0]]
        c = np.asarray(st.point, float)
        S = np.zeros((3, beam.n_full))
        for i in ids:
            r = beam.nodes[i] - c
            S[2, 6 * i + 2] = 1.0
            if st.component == "fuselage":       # pitching moment about the y axis at the cut
                S[0, 6 * i + 0] += r[2]
                S[0, 6 * i + 2] += -r[0]
                S[0, 6 * i + 4] += 1.0
            else:
                S[0, 6 * i + 2] += r[1]
                S[0, 6 * i + 1] += -r[2]
                S[0, 6 * i + 3] += 1.0
                S[1, 6 * i + 0] += r[2]
                S[1, 6 * i + 2] += -r[0]
                S[1, 6 * i + 4] += 1.0
        rows.append(st.scale * (S @ beam.M_full @ phi))
    return np.vstack(rows) if rows else np.zeros((0, phi.shape[1]))


def structural_outputs(beam: BeamModel, modal: ModalModel,
                       layout: Layout = GRA) -> StructuralOutputs:
    """Sensor, inertial-load and mode-displacement rows (see :class:`StructuralOutputs`)."""
    phi = beam.expand(modal.phi)
    sp = sensor_points(beam, layout)
    acc = np.vstack([point_rows(beam, ch, p[None])[0] @ phi for ch, p in sp.values()])
    _, Ht = point_rows(beam, "fuselage", np.array([[beam.x_cg, 0.0, 0.0]]))
    pitch = Ht @ phi
    # moment of nodal forces (outboard of the root station) about the cut point
    yr = layout.y_root_station
    ids = [i for i in beam.chains["wing"] if beam.nodes[i, 1] >= yr - 1e-9]
    i_cut = min(ids, key=lambda i: beam.nodes[i, 1])
    c = beam.nodes[i_cut]
    S = np.zeros((2, beam.n_full))
    Sf = np.zeros((1, beam.n_full))
    for i in ids:
        Sf[0, 6 * i + 2] = 1.0
        r = beam.nodes[i] - c
        # Mx = ry Fz - rz Fy + Mx ; My = rz Fx - rx Fz + My
        S[0, 6 * i + 2] += r[1]
        S[0, 6 * i + 1] += -r[2]
        S[0, 6 * i + 3] += 1.0
        S[1, 6 * i + 0] += r[2]
        S[1, 6 * i + 2] += -r[0]
        S[1, 6 * i + 4] += 1.0
    inertial = S @ beam.M_full @ phi
    # the beam element crossing the cut carries the internal load (its node-side forces)
    e = next(el for el in beam.elements if el["comp"] == "wing" and el["n2"] == i_cut)
    Ke = e["T"].T @ sum(e["parts"].values()) @ e["T"]
    Kcut = np.zeros((beam.n_full, beam.n_full))
    Kcut[np.ix_(e["dofs"][6:], e["dofs"])] = Ke[6:]
    md = S @ Kcut @ phi
    return StructuralOutputs(sensor_names=tuple(sp), acc=acc, pitch=pitch, inertial=inertial,
                             mode_displacement=md, inertial_shear=Sf @ beam.M_full @ phi)
