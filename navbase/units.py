"""Named physical constants and unit conversions used by every stage (WGS-84, the paper's R, g).

Angles are radians inside navcert; degrees, arc-seconds, °/h and µg appear only at the
edges (reports, configuration, vendor fields). Multiply a value in the unit on the left
of ``_TO_`` by the constant to get the unit on the right.
"""

from __future__ import annotations

import math

# --- time -------------------------------------------------------------------------------
NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000
NS_PER_US = 1_000
S_PER_H = 3600.0
S_PER_WEEK = 604_800

# --- angles -----------------------------------------------------------------------------
DEG_TO_RAD = math.pi / 180.0
RAD_TO_DEG = 180.0 / math.pi
ARCSEC_TO_RAD = DEG_TO_RAD / 3600.0
RAD_TO_ARCSEC = 1.0 / ARCSEC_TO_RAD
ARCMIN_TO_RAD = DEG_TO_RAD / 60.0
RAD_TO_ARCMIN = 1.0 / ARCMIN_TO_RAD
DEG_PER_H_TO_RAD_PER_S = DEG_TO_RAD / S_PER_H
RAD_PER_S_TO_DEG_PER_H = 1.0 / DEG_PER_H_TO_RAD_PER_S
DEG_PER_SQRT_H_TO_RAD_PER_SQRT_S = DEG_TO_RAD / 60.0  # sqrt(3600 s) = 60

# --- accelerations ----------------------------------------------------------------------
G0_MPS2 = 9.80665  # standard gravity, used to define micro-g
UG_TO_MPS2 = 1e-6 * G0_MPS2
MPS2_TO_UG = 1.0 / UG_TO_MPS2

# --- lengths ----------------------------------------------------------------------------
NMI_TO_M = 1852.0
M_TO_NMI = 1.0 / NMI_TO_M

# --- WGS-84 -----------------------------------------------------------------------------
WGS84_A_M = 6_378_137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_OMEGA_IE_RADPS = 7.292115e-5

# --- the seed paper's constants (MODEL.md) -----------------------------------------------
PAPER_R_M = 6_370_000.0
PAPER_G_MPS2 = 9.81
PAPER_V_MPS = 200.0
