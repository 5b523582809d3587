"""Beam-stick finite-element half model of the GRA-like aircraft.

Source: chapter 2 of the thesis the package follows (a GRA regional aircraft, beam-stick FE and
DLM aeroservoelastic model), Table 2.2 for the symmetric modes.

Symmetric half model: fuselage, right wing and right horizontal tail as 3-D Euler–Bernoulli
beams (6 DOF per node) with lumped masses and chordwise cg offsets. Nodes on the plane of
symmetry (y = 0) have v, theta_x, theta_z suppressed, leaving the free–free symmetric rigid
motions (surge, heave, pitch); surge is dropped, heave and pitch about the cg are kept.

The mass budget and the stiffness laws are *assumptions* for a regional turboprop of this size
(the original NeoCASS data is not public); the stiffness parameters are tuned by least squares
so the symmetric elastic modes match Table 2.2. Modes are paired with the table by *shape*
(:func:`assign_targets`): each mode's strain energy is split by component and deformation type
(:data:`ENERGY_CLASSES`) and compared with the shape Table 2.2 describes for each target. The
HT torsion stiffness is not tuned (no target describes an HT torsion mode): it is tied to the
HT bending stiffness by the wing's own GJ/EI ratio (:func:`tie_ht_torsion`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares

from .geometry import GRA, Layout

__all__ = [
    "TARGETS", "TARGETS_HZ", "TargetMode", "ENERGY_CLASSES", "MassBudget", "Stiffness",
    "BeamModel", "ModalModel", "build_beam_model", "modal_analysis", "tune_stiffness",
    "classify_modes", "TunedStructure", "assign_targets", "shape_overlap", "tie_ht_torsion",
    "strain_energy_shares", "kinetic_energy_shares", "pairing_cost", "TUNED_STIFFNESS",
    "TUNED_MASSES",
]

#: Strain-energy classes of :func:`strain_energy_shares` (component, deformation type). Axial
#: strain energy (negligible in these modes) is counted with in-plane bending (wing, HT) and
#: with bending (fuselage, whose lateral bending and torsion the symmetry plane suppresses).
ENERGY_CLASSES = ("wing bending", "wing torsion", "wing in-plane", "fuselage bending",
                  "HT bending", "HT torsion", "HT in-plane")


@dataclass(frozen=True)
class TargetMode:
    """One symmetric mode of Table 2.2 and the shape its description implies.

    ``shape`` gives the strain-energy share the description implies per
    :data:`ENERGY_CLASSES` entry (equal shares for a mixed description such as "wing, HT and
    fuselage bending"); :func:`shape_overlap` compares it with a computed mode.
    """

    name: str
    hz: float
    description: str
    shape: dict
    weight: float = 1.0


_THIRD = 1.0 / 3.0
#: Table 2.2 of the thesis (modes 5-11 of the symmetric model) plus the first wing torsion
#: quoted in its text (31.74 Hz).
TARGETS = (
    TargetMode("wing 1st bending", 3.763, "First wing bending", {"wing bending": 1.0}),
    TargetMode("wing + fuselage bending", 4.784, "Wing and fuselage bending",
               {"wing bending": 0.5, "fuselage bending": 0.5}),
    TargetMode("HT + fuselage bending", 9.339, "Horizontal tail and fuselage bending",
               {"HT bending": 0.5, "fuselage bending": 0.5}),
    TargetMode("wing 1st in-plane", 9.662, "First wing in-plane bending", {"wing in-plane": 1.0}),
    TargetMode("wing 2nd bending", 12.205, "Second wing bending", {"wing bending": 1.0}),
    TargetMode("wing + HT + fuselage (1)", 14.671, "Wing, horizontal tail and fuselage bending",
               {"wing bending": _THIRD, "HT bending": _THIRD, "fuselage bending": _THIRD}),
    # The stick's next wing/fuselage bending mode sits ~25 % above this target whatever the
    # stiffness laws (it moves with the 2nd wing bending); a full-weight residual would pull
    # the 1st wing bending 9 % off instead, so this one is fitted with a low weight and left to
    # the modal update.
    TargetMode("wing + HT + fuselage (2)", 17.962, "Wing, horizontal tail and fuselage bending",
               {"wing bending": _THIRD, "HT bending": _THIRD, "fuselage bending": _THIRD},
               weight=0.2),
    TargetMode("wing 1st torsion", 31.74, "First wing torsion (text: 31.74 Hz)",
               {"wing torsion": 1.0}),
)
#: Target frequencies by name (Hz).
TARGETS_HZ = {t.name: t.hz for t in TARGETS}

_WING_Y = np.array([0.0, 1.5, 2.5, 3.5, 4.35, 5.2, 6.2, 7.3, 8.74, 9.9, 11.1, 12.236, 13.3,
                    14.4, 15.5, 16.606, 17.48])
_HT_Y = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.1, 6.15])
_FUS_X = np.array([0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.181, 19.5, 22.0, 24.5, 27.0, 29.5,
                   32.0, 34.5, 37.505, 40.69])


@dataclass(frozen=True)
class MassBudget:
    """Half-aircraft mass budget (kg); an assumption for a ~46 t regional turboprop.

    Wing structure and HT are distributed proportionally to chord squared, fuel to chord squared
    between the root station and 85 % semispan, the fuselage (structure, payload, systems)
    linearly in x so the cg sits ``static_margin`` ahead of the VLM neutral point.
    """

    total: float = 23_000.0
    wing_structure: float = 2_530.0
    fuel: float = 4_500.0
    engine: float = 1_500.0
    htail: float = 390.0
    vtail: float = 260.0
    engine_offset: tuple[float, float, float] = (-2.0, 0.0, -0.5)
    wing_cg_frac: float = 0.43       # structure cg as chord fraction (fuel at the elastic axis)
    vtail_offset_z: float = 2.5
    fuel_eta: float = 0.60           # outboard end of the fuel tank (fraction of semispan)

    @property
    def fuselage(self) -> float:
        """Mass left for fuselage, payload and systems (kg)."""
        return (self.total - self.wing_structure - self.fuel - self.engine - self.htail
                - self.vtail)


@dataclass(frozen=True)
class Stiffness:
    """Stiffness parameters tuned against Table 2.2 (SI units, N m^2).

    Wing: ``EI_flap(y) = ei_wing (c/c_r)^n_wing``, ``EI_inplane = ei_wing_inplane (c/c_r)^n_wing``,
    ``GJ = gj_wing (c/c_r)^4``. Fuselage EI forward/aft of the wing; HT ``EI, GJ ∝ (c/c_r)^3``
    (``gj_ht`` is set by :func:`tie_ht_torsion` in the tuning, not fitted).
    """

    ei_wing: float = 9.0e8
    n_wing: float = 3.0
    gj_wing: float = 3.6e9
    ei_wing_inplane: float = 6.0e9
    ei_fus_fwd: float = 3.0e9
    ei_fus_aft: float = 2.0e9
    ei_ht: float = 2.0e7
    gj_ht: float = 4.0e6

    def as_vector(self) -> np.ndarray:
        """Parameters as the tuning vector (logs, exponent linear)."""
        return np.array([np.log(self.ei_wing), self.n_wing, np.log(self.gj_wing),
                         np.log(self.ei_wing_inplane), np.log(self.ei_fus_fwd),
                         np.log(self.ei_fus_aft), np.log(self.ei_ht), np.log(self.gj_ht)])

    @classmethod
    def from_vector(cls, v: np.ndarray) -> Stiffness:
        """Inverse of :meth:`as_vector`."""
        e = np.exp(v)
        return cls(ei_wing=e[0], n_wing=float(v[1]), gj_wing=e[2], ei_wing_inplane=e[3],
                   ei_fus_fwd=e[4], ei_fus_aft=e[5], ei_ht=e[6], gj_ht=e[7])


@dataclass
class BeamModel:
    """Assembled half model: free DOFs only.

    Attributes
    ----------
    nodes : (nn, 3) node coordinates; ``group`` the component of each node
    M, K : (nf, nf) mass and stiffness on the free DOFs
    free : (nf,) indices of the free DOFs into the 6*nn full vector
    elements : list of dicts with node ids, rotation, local stiffness parts and component
    x_cg : cg x of the half model
    """

    nodes: np.ndarray
    group: np.ndarray
    M: np.ndarray
    K: np.ndarray
    free: np.ndarray
    elements: list
    node_mass: np.ndarray
    x_cg: float
    chains: dict = field(default_factory=dict)
    M_full: np.ndarray | None = field(default=None, repr=False)
    layout: Layout = field(repr=False, default=GRA)

    @property
    def n_full(self) -> int:
        """Number of DOFs before constraints (6 per node)."""
        return 6 * len(self.nodes)

    def expand(self, phi_free: np.ndarray) -> np.ndarray:
        """Free-DOF vectors (nf, ...) to full (6 nn, ...), constrained DOFs zero."""
        out = np.zeros((self.n_full,) + phi_free.shape[1:])
        out[self.free] = phi_free
        return out

    def node_index(self, group: str, coord: float) -> int:
        """Node of ``group`` closest to ``coord`` (y for wing/HT, x for the fuselage)."""
        ids = np.flatnonzero(self.group == group)
        axis = 0 if group == "fuselage" else 1
        return int(ids[np.argmin(np.abs(self.nodes[ids, axis] - coord))])


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def _point_mass(m: float, r, inertia=(0.0, 0.0, 0.0)) -> np.ndarray:
    """6x6 nodal mass of a point mass m at offset r from the node, plus own rotary inertia."""
    r = np.asarray(r, float)
    T = np.hstack([np.eye(3), -_skew(r)])          # velocity of the mass point = u + theta x r
    return m * T.T @ T + np.diag([0, 0, 0, *inertia])


def _local_stiffness(L: float, EA: float, GJ: float, EIy: float, EIz: float) -> dict:
    """12x12 local stiffness split into axial, torsion, bending-y (flap) and bending-z parts."""
    parts = {k: np.zeros((12, 12)) for k in ("axial", "torsion", "flap", "inplane")}
    a = np.array([[1, -1], [-1, 1]], float)
    parts["axial"][np.ix_([0, 6], [0, 6])] = EA / L * a
    parts["torsion"][np.ix_([3, 9], [3, 9])] = GJ / L * a
    bz = np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                   [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]]) / L ** 3
    parts["inplane"][np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] = EIz * bz
    sgn = np.diag([1, -1, 1, -1])                   # theta_y = -dw/dx in the x-z plane
    parts["flap"][np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] = EIy * sgn @ bz @ sgn
    return parts


def _rotation(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    e1 = (p2 - p1) / np.linalg.norm(p2 - p1)
    e3 = np.array([0.0, 0.0, 1.0]) - e1[2] * e1     # local z as close to vertical as possible
    e3 /= np.linalg.norm(e3)
    return np.vstack([e1, np.cross(e3, e1), e3])


def build_beam_model(stiffness: Stiffness, *, x_cg: float, masses: MassBudget | None = None,
                     layout: Layout = GRA) -> BeamModel:
    """Assemble the half model for given stiffness parameters and cg position.

    Parameters
    ----------
    stiffness : Stiffness
        Beam stiffness parameters.
    x_cg : float
        Required cg x (m); the fuselage mass distribution is made linear in x to hit it.
    masses : MassBudget, optional
        Mass budget (default :class:`MassBudget`).
    layout : Layout
        Geometry.

    Returns
    -------
    BeamModel
    """
    mb = masses or MassBudget()
    w, h = layout.wing, layout.htail
    nodes, group = [], []
    for x in _FUS_X:
        nodes.append((x, 0.0, 0.0))
        group.append("fuselage")
    fus_ids = np.arange(len(_FUS_X))
    i_wroot = int(np.argmin(np.abs(_FUS_X - w.x_ea(0.0))))
    i_hroot = int(np.argmin(np.abs(_FUS_X - h.x_ea(0.0))))
    wing_ids, ht_ids = [i_wroot], [i_hroot]
    for chain, ys, surf in ((wing_ids, _WING_Y, w), (ht_ids, _HT_Y, h)):
        for y in ys[1:]:
            chain.append(len(nodes))
            nodes.append((float(surf.x_ea(y)), y, 0.0))
            group.append("wing" if surf is w else "htail")
    nodes = np.array(nodes)
    group = np.array(group)
    nn = len(nodes)

    # ---- masses (lumped with tributary lengths)
    Mn = np.zeros((nn, 6, 6))
    node_mass = np.zeros(nn)

    def trib(s):
        t = np.zeros_like(s)
        d = np.diff(s)
        t[:-1] += d / 2
        t[1:] += d / 2
        return t

    cw = w.chord(_WING_Y)
    tw = trib(_WING_Y)
    ms = tw * cw ** 2
    ms *= mb.wing_structure / ms.sum()
    fuel_on = (_WING_Y >= layout.y_root_station) & (_WING_Y <= mb.fuel_eta * w.semispan)
    mf = tw * cw ** 2 * fuel_on
    mf *= mb.fuel / mf.sum()
    for j, nid in enumerate(wing_ids):
        c = cw[j]
        off = (mb.wing_cg_frac - w.x_ea_frac) * c
        Mn[nid] += _point_mass(ms[j], (off, 0, 0), (ms[j] * (0.05 * c) ** 2,
                                                    ms[j] * (0.22 * c) ** 2,
                                                    ms[j] * (0.22 * c) ** 2))
        Mn[nid] += _point_mass(mf[j], (0, 0, 0), (0.0, mf[j] * (0.12 * c) ** 2,
                                                  mf[j] * (0.12 * c) ** 2))
    ie = wing_ids[int(np.argmin(np.abs(_WING_Y - layout.engine_y)))]
    Mn[ie] += _point_mass(mb.engine, mb.engine_offset, (mb.engine * 0.8 ** 2,) * 3)
    ch = h.chord(_HT_Y)
    mh = trib(_HT_Y) * ch ** 2
    mh *= mb.htail / mh.sum()
    for j, nid in enumerate(ht_ids):
        c = ch[j]
        Mn[nid] += _point_mass(mh[j], (0.05 * c, 0, 0), (mh[j] * (0.05 * c) ** 2,
                                                         mh[j] * (0.22 * c) ** 2,
                                                         mh[j] * (0.22 * c) ** 2))
    Mn[i_hroot] += _point_mass(mb.vtail, (0.0, 0.0, mb.vtail_offset_z), (mb.vtail * 1.0,) * 3)
    # fuselage: linear density in x, solved so the total cg is x_cg
    m_other = sum(Mn[i][0, 0] for i in range(nn))
    # first moment in x of the point masses including offsets: sum m (x_node + r_x);
    # the (w, theta_y) coupling term of _point_mass is m r_x with a minus sign
    mx_other = sum(Mn[i][0, 0] * nodes[i, 0] - Mn[i][2, 4] for i in range(nn))
    tf = trib(_FUS_X)
    xm = _FUS_X.mean()
    A = np.array([[tf.sum(), (tf * (_FUS_X - xm)).sum()],
                  [(tf * _FUS_X).sum(), (tf * _FUS_X * (_FUS_X - xm)).sum()]])
    rhs = np.array([mb.fuselage, (mb.fuselage + m_other) * x_cg - mx_other])
    a, b = np.linalg.solve(A, rhs)
    mfus = tf * (a + b * (_FUS_X - xm))
    if np.any(mfus <= 0):
        raise ValueError("the cg cannot be reached with a positive linear fuselage mass")
    for j, nid in enumerate(fus_ids):
        Mn[nid] += _point_mass(mfus[j], (0, 0, 0), (mfus[j] * 1.5 ** 2, mfus[j] * 1.0 ** 2,
                                                    mfus[j] * 1.0 ** 2))
    for i in range(nn):
        node_mass[i] = Mn[i][0, 0]

    # ---- beams
    s = stiffness
    elements = []

    def add(n1, n2, comp, EA, GJ, EIy, EIz):
        p1, p2 = nodes[n1], nodes[n2]
        R = _rotation(p1, p2)
        parts = _local_stiffness(float(np.linalg.norm(p2 - p1)), EA, GJ, EIy, EIz)
        elements.append(dict(n1=n1, n2=n2, comp=comp, R=R, parts=parts))

    for j in range(len(_FUS_X) - 1):
        ei = s.ei_fus_fwd if _FUS_X[j] < _FUS_X[i_wroot] else s.ei_fus_aft
        add(fus_ids[j], fus_ids[j + 1], "fuselage", 2e10, 1e10, ei, 3 * ei)
    for j in range(len(wing_ids) - 1):
        r = (0.5 * (cw[j] + cw[j + 1]) / w.c_root)
        add(wing_ids[j], wing_ids[j + 1], "wing", 2e10, s.gj_wing * r ** 4,
            s.ei_wing * r ** s.n_wing, s.ei_wing_inplane * r ** s.n_wing)
    for j in range(len(ht_ids) - 1):
        r = (0.5 * (ch[j] + ch[j + 1]) / h.c_root)
        add(ht_ids[j], ht_ids[j + 1], "htail", 2e10, s.gj_ht * r ** 3, s.ei_ht * r ** 3,
            20 * s.ei_ht * r ** 3)

    nf = 6 * nn
    K = np.zeros((nf, nf))
    for e in elements:
        T = np.kron(np.eye(4), e["R"])
        Kl = sum(e["parts"].values())
        dofs = np.r_[6 * e["n1"]:6 * e["n1"] + 6, 6 * e["n2"]:6 * e["n2"] + 6]
        K[np.ix_(dofs, dofs)] += T.T @ Kl @ T
        e["T"], e["dofs"] = T, dofs
    M = sla.block_diag(*Mn)
    fixed = [6 * i + d for i in range(nn) if abs(nodes[i, 1]) < 1e-9 for d in (1, 3, 5)]
    free = np.setdiff1d(np.arange(nf), fixed)
    chains = {"wing": list(wing_ids), "htail": list(ht_ids), "fuselage": list(fus_ids)}
    return BeamModel(nodes=nodes, group=group, M=M[np.ix_(free, free)],
                     K=K[np.ix_(free, free)], free=free, elements=elements,
                     node_mass=node_mass, x_cg=x_cg, chains=chains, M_full=M, layout=layout)


def rigid_modes(model: BeamModel) -> np.ndarray:
    """Heave and pitch (about the cg) on the free DOFs, M-orthonormal."""
    nn = len(model.nodes)
    heave = np.zeros(6 * nn)
    pitch = np.zeros(6 * nn)
    for i, (x, _y, z) in enumerate(model.nodes):
        heave[6 * i + 2] = 1.0
        # rotation theta_y about (x_cg, 0, 0): u = theta * z, w = -theta * (x - x_cg)
        pitch[6 * i + 0] = z
        pitch[6 * i + 2] = -(x - model.x_cg)
        pitch[6 * i + 4] = 1.0
    R = np.column_stack([heave, pitch])[model.free]
    # M-orthonormalise (Gram-Schmidt keeps heave pure)
    out = np.zeros_like(R)
    for j in range(2):
        v = R[:, j].copy()
        for i in range(j):
            v -= (out[:, i] @ model.M @ v) * out[:, i]
        out[:, j] = v / np.sqrt(v @ model.M @ v)
    return out


@dataclass
class ModalModel:
    """Modal basis: 2 rigid (heave, pitch) + elastic modes, unit modal mass.

    Attributes
    ----------
    freqs_hz : (ne,) elastic natural frequencies
    phi : (nf, 2 + ne) mode shapes on the free DOFs
    labels : list of str, mode type of each elastic mode
    energy : (ne, 7) strain-energy shares per :data:`ENERGY_CLASSES` entry
    kinetic : (ne, 3) kinetic-energy shares [wing, fuselage, HT]
    """

    beam: BeamModel
    freqs_hz: np.ndarray
    phi: np.ndarray
    labels: list
    energy: np.ndarray
    kinetic: np.ndarray | None = None


_CLASS_OF = {("wing", "flap"): 0, ("wing", "torsion"): 1, ("wing", "inplane"): 2,
             ("wing", "axial"): 2, ("fuselage", "flap"): 3, ("fuselage", "inplane"): 3,
             ("fuselage", "axial"): 3, ("fuselage", "torsion"): 3, ("htail", "flap"): 4,
             ("htail", "torsion"): 5, ("htail", "inplane"): 6, ("htail", "axial"): 6}


def strain_energy_shares(model: BeamModel, phi_full: np.ndarray) -> np.ndarray:
    """Strain-energy share of each :data:`ENERGY_CLASSES` entry for each column of ``phi_full``.

    Parameters
    ----------
    model : BeamModel
    phi_full : (6 nn, nm) mode shapes on the full DOF vector

    Returns
    -------
    (nm, 7) array, rows sum to 1
    """
    E = np.zeros((phi_full.shape[1], len(ENERGY_CLASSES)))
    for e in model.elements:
        ul = e["T"] @ phi_full[e["dofs"]]
        for key, Kp in e["parts"].items():
            E[:, _CLASS_OF[(e["comp"], key)]] += 0.5 * np.einsum("im,ij,jm->m", ul, Kp, ul)
    return E / np.maximum(E.sum(axis=1, keepdims=True), 1e-300)


def kinetic_energy_shares(model: BeamModel, phi_full: np.ndarray) -> np.ndarray:
    """Kinetic-energy share of wing, fuselage (with the fin) and HT for each column.

    Returns
    -------
    (nm, 3) array [wing, fuselage, HT], rows sum to 1
    """
    M = model.M_full
    out = np.zeros((phi_full.shape[1], 3))
    for c, g in enumerate(("wing", "fuselage", "htail")):
        d = np.concatenate([np.arange(6 * i, 6 * i + 6) for i in np.flatnonzero(model.group == g)])
        out[:, c] = np.einsum("im,ij,jm->m", phi_full[d], M[np.ix_(d, d)], phi_full[d])
    return out / np.maximum(out.sum(axis=1, keepdims=True), 1e-300)


def classify_modes(energy: np.ndarray) -> list[str]:
    """A readable label per mode from its strain-energy shares (classes above 15 %)."""
    out = []
    for row in energy:
        parts = [f"{ENERGY_CLASSES[i]} {100 * row[i]:.0f}%" for i in np.argsort(row)[::-1]
                 if row[i] > 0.15]
        out.append(", ".join(parts))
    return out


def modal_analysis(model: BeamModel, *, f_max: float = 40.0) -> ModalModel:
    """Free–free symmetric modes up to ``f_max`` Hz (surge dropped, heave/pitch exact)."""
    n_want = min(model.M.shape[0], 40)
    w2, V = sla.eigh(model.K, model.M, subset_by_index=[0, n_want - 1])
    w2 = np.clip(w2, 0.0, None)
    f = np.sqrt(w2) / (2 * np.pi)
    el = (f > 0.5) & (f <= f_max)
    R = rigid_modes(model)
    phi = np.column_stack([R, V[:, el]])
    full = model.expand(V[:, el])
    energy = strain_energy_shares(model, full)
    return ModalModel(beam=model, freqs_hz=f[el], phi=phi, labels=classify_modes(energy),
                      energy=energy, kinetic=kinetic_energy_shares(model, full))


def shape_overlap(energy: np.ndarray, target: TargetMode) -> np.ndarray:
    """Overlap ``sum_c min(e_c, s_c)`` in [0, 1] of modes' strain-energy shares ``e`` with the
    shape ``s`` a target's description implies (1: the described components carry all the
    strain energy in the described proportions; 0: none of it)."""
    s = np.array([target.shape.get(c, 0.0) for c in ENERGY_CLASSES])
    return np.minimum(np.atleast_2d(energy), s[None]).sum(axis=1)


#: Weight of the log-frequency distance in the pairing cost (only breaks ties between modes of
#: the same shape, e.g. 1st vs 2nd wing bending) and the smallest admissible shape overlap.
PAIRING_FREQ_WEIGHT = 0.2
PAIRING_MIN_OVERLAP = 0.25


def pairing_cost(freqs: np.ndarray, energy: np.ndarray,
                 targets: tuple[TargetMode, ...] = TARGETS) -> np.ndarray:
    """(n_targets, n_modes) cost ``-overlap + w |log(f / f_target)|`` (inf if inadmissible)."""
    f = np.asarray(freqs, float)
    C = np.empty((len(targets), len(f)))
    for i, t in enumerate(targets):
        ov = shape_overlap(energy, t)
        C[i] = -ov + PAIRING_FREQ_WEIGHT * np.abs(np.log(np.maximum(f, 1e-6) / t.hz))
        C[i, ov < PAIRING_MIN_OVERLAP] = np.inf
    return C


def assign_targets(freqs: np.ndarray, energy: np.ndarray,
                   targets: tuple[TargetMode, ...] = TARGETS) -> dict[str, int]:
    """Pair the Table 2.2 targets with computed modes by shape.

    A one-to-one assignment (:func:`scipy.optimize.linear_sum_assignment`) minimising
    :func:`pairing_cost`: the strain-energy overlap with the described shape decides, the
    frequency distance only separates modes of the same shape. A target with no mode of
    overlap >= ``PAIRING_MIN_OVERLAP`` stays unpaired (absent from the result).

    Returns
    -------
    dict target name -> index into ``freqs``
    """
    from scipy.optimize import linear_sum_assignment

    C = pairing_cost(freqs, energy, targets)
    big = 1e6
    rows, cols = linear_sum_assignment(np.where(np.isfinite(C), C, big))
    return {targets[r].name: int(c) for r, c in zip(rows, cols, strict=True) if C[r, c] < big}


def tie_ht_torsion(st: Stiffness) -> Stiffness:
    """HT torsion stiffness from its bending stiffness and the wing's GJ/EI ratio.

    No Table 2.2 mode is an HT torsion mode, so ``gj_ht`` has no frequency to be tuned to;
    the HT box is assumed built like the wing box (same torsion-to-bending stiffness ratio at
    the root). Tuning it freely let it fall to fit a bending target (HT GJ ~740x below the
    wing's, an 18 Hz HT torsion mode and HT flutter at ~258 m/s).
    """
    from dataclasses import replace

    return replace(st, gj_ht=st.ei_ht * st.gj_wing / st.ei_wing)


def _unpack(v: np.ndarray, masses: MassBudget) -> tuple[Stiffness, MassBudget]:
    from dataclasses import replace

    mb = replace(masses, fuel=float(np.exp(v[8])), fuel_eta=float(v[10]),
                 engine_offset=(float(v[9]), masses.engine_offset[1], masses.engine_offset[2]))
    return tie_ht_torsion(Stiffness.from_vector(v[:8])), mb


def _residual(v, x_cg, masses):
    """Weighted log-frequency errors of the shape-paired modes plus shape residuals.

    The pairing is redone by shape (:func:`assign_targets`) at every evaluation, so the
    residual is only piecewise smooth where two modes of similar energy shares trade places;
    tracking the start shapes by MAC instead let the fit morph modes into other shapes.
    """
    st, mb = _unpack(v, masses)
    mm = modal_analysis(build_beam_model(st, x_cg=x_cg, masses=mb), f_max=80.0)
    a = assign_targets(mm.freqs_hz, mm.energy)
    res = [t.weight * np.log(mm.freqs_hz[a[t.name]] / t.hz) if t.name in a else 1.0
           for t in TARGETS]
    # keep every paired mode's shape close to its description (a mode may not reach a target
    # frequency by turning into another shape)
    ov = [shape_overlap(mm.energy[a[t.name]], t)[0] if t.name in a else 0.0 for t in TARGETS]
    return np.r_[res, SHAPE_RESIDUAL_WEIGHT * (1.0 - np.array(ov))]


#: Weight of the (1 - shape overlap) residuals in :func:`tune_stiffness`.
SHAPE_RESIDUAL_WEIGHT = 0.05


@dataclass(frozen=True)
class TunedStructure:
    """Result of :func:`tune_stiffness`: parameters, masses, and the fit residuals."""

    stiffness: Stiffness
    masses: MassBudget
    rel_errors: np.ndarray
    nfev: int


def tune_stiffness(*, x_cg: float, masses: MassBudget | None = None,
                   start: Stiffness | None = None, max_nfev: int = 200,
                   restarts: int = 2) -> TunedStructure:
    """Least-squares fit of stiffness (and fuel mass, engine offset) to Table 2.2.

    Ten parameters (seven of :class:`Stiffness` -- ``gj_ht`` is tied by
    :func:`tie_ht_torsion` --, the half-model fuel mass, the engine cg offset ahead of the
    elastic axis and the outboard end of the fuel tank) against the eight target frequencies
    of the shape-paired modes (log-frequency residuals) plus small shape residuals; bounds
    within a factor ~20 of the guess.

    Parameters
    ----------
    x_cg : float
        cg x (m) the mass distribution is set to.
    masses : MassBudget, optional
    start : Stiffness, optional
        Initial guess.
    max_nfev : int
        Evaluation budget per :func:`scipy.optimize.least_squares` call.
    restarts : int
        Restarts from the last point (the shape pairing makes the residual piecewise smooth).
    """
    mb = masses or MassBudget()
    v0 = np.r_[(start or Stiffness()).as_vector(), np.log(mb.fuel), mb.engine_offset[0],
               mb.fuel_eta]
    lo, hi = v0 - 3.0, v0 + 3.0
    lo[1], hi[1] = 1.5, 5.0
    lo[8], hi[8] = np.log(1500.0), np.log(7000.0)
    lo[9], hi[9] = -3.5, -1.0
    lo[10], hi[10] = 0.4, 0.9
    v = np.clip(v0, lo + 1e-9, hi - 1e-9)
    nfev = 0
    for _ in range(restarts):
        sol = least_squares(_residual, v, args=(x_cg, mb), max_nfev=max_nfev,
                            diff_step=3e-3, bounds=(lo, hi), x_scale="jac")
        v, nfev = sol.x, nfev + sol.nfev
    st, mb = _unpack(v, mb)
    w = np.array([t.weight for t in TARGETS])
    rel = np.exp(sol.fun[:len(TARGETS)] / w) - 1.0
    return TunedStructure(stiffness=st, masses=mb, rel_errors=rel, nfev=nfev)


#: Result of :func:`tune_stiffness` (shape pairing, HT torsion tied) from an engineering start,
#: cg from the static margin; kept so a data rebuild without re-tuning is deterministic. The
#: FE-level frequency errors it leaves are listed in the aircraft results README.
TUNED_STIFFNESS = tie_ht_torsion(Stiffness(
    ei_wing=1.106367e9, n_wing=4.007080, gj_wing=2.624836e9, ei_wing_inplane=6.966069e9,
    ei_fus_fwd=2.722298e9, ei_fus_aft=1.851268e9, ei_ht=1.987602e7, gj_ht=0.0))
TUNED_MASSES = MassBudget(fuel=4270.382, engine_offset=(-1.990715, 0.0, -0.5), fuel_eta=0.85)
