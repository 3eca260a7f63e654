"""JSBSim's units to SI and back: the one place in sitl/ where feet, slugs and pounds appear.

JSBSim works in feet, seconds, slugs, pounds-force and radians; everything outside the aircraft
XML and this module is SI. The factors are exact by definition (international foot and pound).
"""

from __future__ import annotations

from flightcore.constants import STANDARD_GRAVITY_MPS2

M_PER_FT = 0.3048
M_PER_IN = 0.0254
KG_PER_LB = 0.45359237
N_PER_LBF = KG_PER_LB * STANDARD_GRAVITY_MPS2  # 4.4482216152605
KG_PER_SLUG = N_PER_LBF / M_PER_FT  # 1 slug = 1 lbf*s^2/ft = 14.59390293720636 kg
NM_PER_LBFFT = N_PER_LBF * M_PER_FT
KGM2_PER_SLUGFT2 = KG_PER_SLUG * M_PER_FT * M_PER_FT
KGPM3_PER_SLUGPFT3 = KG_PER_SLUG / M_PER_FT**3


def m_from_ft(x_ft: float) -> float:
    """Length (or velocity in ft/s, acceleration in ft/s^2) to metres (m/s, m/s^2)."""
    return x_ft * M_PER_FT


def ft_from_m(x_m: float) -> float:
    """Metres (m/s, m/s^2) to feet (ft/s, ft/s^2)."""
    return x_m / M_PER_FT


def m_from_in(x_in: float) -> float:
    """Inches (JSBSim's structural frame) to metres."""
    return x_in * M_PER_IN


def in_from_m(x_m: float) -> float:
    """Metres to inches (JSBSim's structural frame)."""
    return x_m / M_PER_IN


def n_from_lbf(f_lbf: float) -> float:
    """Pounds-force to newtons."""
    return f_lbf * N_PER_LBF


def lbf_from_n(f_n: float) -> float:
    """Newtons to pounds-force."""
    return f_n / N_PER_LBF


def nm_from_lbfft(m_lbfft: float) -> float:
    """Moment in lbf*ft to N*m."""
    return m_lbfft * NM_PER_LBFFT


def kg_from_slug(m_slug: float) -> float:
    """Mass in slugs to kilograms."""
    return m_slug * KG_PER_SLUG


def kg_from_lb(w_lb: float) -> float:
    """JSBSim's weight in pounds (pound-mass at standard gravity) to kilograms."""
    return w_lb * KG_PER_LB


def lb_from_kg(m_kg: float) -> float:
    """Kilograms to JSBSim's weight in pounds."""
    return m_kg / KG_PER_LB


def kgpm3_from_slugpft3(rho_slugpft3: float) -> float:
    """Density in slug/ft^3 to kg/m^3."""
    return rho_slugpft3 * KGPM3_PER_SLUGPFT3


def npm_from_lbfpft(k_lbfpft: float) -> float:
    """Spring stiffness in lbf/ft to N/m."""
    return k_lbfpft * N_PER_LBF / M_PER_FT
