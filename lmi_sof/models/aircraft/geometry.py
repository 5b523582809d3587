"""Planform and layout of the GRA-like regional transport (the thesis' Table 2.1 + assumptions).

Only the numbers of the thesis' Table 2.1 are published (spans and chords). Everything else —
positions, sweeps, elastic-axis location, control-surface extents — is an assumption for a
regional turboprop of this size, chosen once and documented; the rest of the package reads it
from :data:`GRA`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trapezoid", "Layout", "GRA"]


@dataclass(frozen=True)
class Trapezoid:
    """A flat trapezoidal lifting surface (right half), x aft, y right, z up.

    Parameters
    ----------
    name : str
        ``"wing"`` or ``"htail"``.
    x_le_root, z : float
        Root leading-edge x and the surface height (m).
    c_root, c_tip, semispan : float
        Root chord, tip chord, semispan (m).
    sweep_le_deg : float
        Leading-edge sweep (deg).
    x_ea_frac : float
        Elastic (beam) axis as a chord fraction.
    cs_eta : tuple of float
        Spanwise extent of the control surface as fractions of the semispan.
    cs_xi : float
        Hinge line as a chord fraction (control surface aft of it).
    """

    name: str
    x_le_root: float
    z: float
    c_root: float
    c_tip: float
    semispan: float
    sweep_le_deg: float
    x_ea_frac: float
    cs_eta: tuple[float, float]
    cs_xi: float

    def chord(self, y: np.ndarray) -> np.ndarray:
        """Local chord at span station ``y`` (linear taper)."""
        eta = np.clip(np.asarray(y, float) / self.semispan, 0.0, 1.0)
        return self.c_root + eta * (self.c_tip - self.c_root)

    def x_le(self, y: np.ndarray) -> np.ndarray:
        """Leading-edge x at span station ``y``."""
        return self.x_le_root + np.asarray(y, float) * np.tan(np.radians(self.sweep_le_deg))

    def x_ea(self, y: np.ndarray) -> np.ndarray:
        """Elastic-axis x at span station ``y``."""
        return self.x_le(y) + self.x_ea_frac * self.chord(y)

    @property
    def area(self) -> float:
        """Full-span planform area (both halves), m^2."""
        return self.semispan * (self.c_root + self.c_tip)


@dataclass(frozen=True)
class Layout:
    """The whole configuration: surfaces, fuselage length, reference values and stations."""

    wing: Trapezoid
    htail: Trapezoid
    fuselage_length: float
    c_ref: float
    static_margin: float
    y_root_station: float
    engine_y: float
    extra: dict = field(default_factory=dict)

    @property
    def s_ref(self) -> float:
        """Reference area: full wing planform (m^2)."""
        return self.wing.area

    @property
    def b_ref(self) -> float:
        """Reference semichord for the reduced frequency k = omega b / V (eq. 2.3 of the thesis)."""
        return 0.5 * self.c_ref


# Table 2.1: overall length 40.69 m, wing span 34.96, root/tip chord 5.453/1.498,
# HT span 12.30, root/tip chord 3.762/1.349.  c_ref = 3.11 m follows from Table 2.4
# (SM = -Cm/CL * l_a: 2.350 * 3.559 / 2.690 = 3.109 m).  Positions and sweeps are assumptions.
GRA = Layout(
    wing=Trapezoid("wing", x_le_root=15.0, z=0.0, c_root=5.453, c_tip=1.498, semispan=17.48,
                   sweep_le_deg=5.0, x_ea_frac=0.40, cs_eta=(0.70, 0.95), cs_xi=0.70),
    htail=Trapezoid("htail", x_le_root=36.0, z=1.5, c_root=3.762, c_tip=1.349, semispan=6.15,
                    sweep_le_deg=20.0, x_ea_frac=0.40, cs_eta=(0.0, 1.0), cs_xi=0.70),
    fuselage_length=40.69,
    c_ref=3.109,
    static_margin=2.350,
    y_root_station=1.50,   # wing-fuselage junction: where WRBM/WRTM are recovered
    engine_y=5.20,         # turboprop nacelle at 30 % semispan (assumed)
)
