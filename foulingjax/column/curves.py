"""Breakthrough-elution curves (BTEC) and retention profiles (RP) of packed columns, and
the experimental set-up they come from.

The shipped data are the Johnson-lab columns of Li, Scheibe & Johnson (2004, Environ.
Sci. Technol. 38, 5616) and Li & Johnson (2005, Environ. Sci. Technol. 39, 1658), in the
cleaned extract of the lab's IHOP release (provenance in the file header): carboxylate
latex in 510 um glass beads and quartz sand, 3 pore volumes of injection then elution
to 10 PV, the column then cut into ten 2-cm segments.

Set-up constants (stated with the data; the column's inner diameter, 1.5 inch, from the
records of the same release): length 0.20 m, inner diameter 0.0381 m, porosity 0.375
(glass) and 0.36 (quartz), collector diameter 510 um, latex density 1055 kg/m^3,
viscosity 9.8e-4 Pa s, 298.2 K, Hamaker constants 7.17e-21 J (latex-water-glass) and
1.96e-20 J (latex-water-quartz).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["ColumnCurves", "load_curves", "COLUMN_LENGTH", "COLUMN_DIAMETER", "COLLECTOR_DIAMETER", "POROSITY",
           "HAMAKER", "PARTICLE_DENSITY", "VISCOSITY", "TEMPERATURE", "SEGMENT_EDGES",
           "LOG10_QUANTIFICATION_LIMIT", "zeta_model", "peaked"]

COLUMN_LENGTH = 0.20          # m
COLUMN_DIAMETER = 0.0381      # m (1.5 inch)
COLLECTOR_DIAMETER = 510e-6   # m
POROSITY = {"glass": 0.375, "quartz": 0.36}
HAMAKER = {"glass": 7.17e-21, "quartz": 1.96e-20}      # J, latex-water-collector
PARTICLE_DENSITY = 1055.0     # kg/m^3, latex
VISCOSITY = 9.8e-4            # Pa s
TEMPERATURE = 298.2           # K
COLUMN_AREA = math.pi * (0.5 * COLUMN_DIAMETER) ** 2
SEGMENT_EDGES = np.linspace(0.0, 1.0, 11)       # ten 2-cm segments, in column lengths
SEGMENT_MIDS_M = 0.5 * (SEGMENT_EDGES[1:] + SEGMENT_EDGES[:-1]) * COLUMN_LENGTH
# non-detects are stored at log10(QL / 2) = -5.301: the quantification limit is 1e-5 C/C0
LOG10_QUANTIFICATION_LIMIT = -5.0
# the breakthrough front (before 1.2 PV) is set by the arrival time, which the pore
# volume's measurement error shifts; it is not scored (as in the IHOP objective)
BTEC_MIN_PV = 1.2


@dataclass
class ColumnCurves:
    """One column experiment.

    Attributes:
        column_id: ``medium-workbook column`` (replicates of a condition differ here).
        medium: the porous medium, "glass" or "quartz".
        colloid_um: colloid diameter, um.
        velocity_mday: pore velocity, m/day.
        IS_mM: ionic strength, mM.
        chemistry: "favorable" or "unfavorable", as in the data file.
        condition_id: the condition, shared by replicate columns.
        c0_per_ml: influent concentration, colloids per mL (known to about a factor 2).
        btec_pv: pore volumes of the breakthrough-elution points.
        btec_log10: log10 C/C0 at ``btec_pv``.
        btec_censored: which points are non-detects (left-censored at the quantification limit).
        rp_depth_m: mid-depths of the ten 2-cm segments, m.
        rp_log10: log10 retained colloids per segment.
    """

    column_id: str
    medium: str
    colloid_um: float
    velocity_mday: float
    IS_mM: float
    chemistry: str
    condition_id: str
    c0_per_ml: float
    btec_pv: np.ndarray
    btec_log10: np.ndarray
    btec_censored: np.ndarray
    rp_depth_m: np.ndarray
    rp_log10: np.ndarray

    @property
    def favourable(self):
        """Whether the column ran under favourable (attractive) chemistry."""
        return self.chemistry == "favorable"

    @property
    def scored(self):
        """Mask of the BTEC points that enter the objective (after the front)."""
        return self.btec_pv > BTEC_MIN_PV


def default_data_path():
    """The packaged column data file, ``foulingjax/data/johnson_columns_li.csv`` (an importlib resource)."""
    return resources.files("foulingjax").joinpath("data/johnson_columns_li.csv")


def load_curves(path=None, **select):
    """Columns from a data file in the layout of ``johnson_columns_li.csv`` (header lines
    start with ``#``), in file order, optionally selected by equality on condition
    fields (``medium="quartz"``, ``chemistry="unfavorable"``, ...)."""
    path = default_data_path() if path is None else Path(path)
    with open(path) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    cols = {}
    for r in rows:
        key = f"{r['medium']}-{r['workbook_col']}"
        cols.setdefault(key, []).append(r)
    out = []
    for key, rs in cols.items():
        r0 = rs[0]
        btec = [r for r in rs if r["curve"] in ("BTEC", "BTEC_ND")]
        rp = [r for r in rs if r["curve"] == "RP"]
        c = ColumnCurves(
            column_id=key, medium=r0["medium"], colloid_um=float(r0["colloid_um"]),
            velocity_mday=float(r0["velocity_mday"]), IS_mM=float(r0["IS_mM"]), chemistry=r0["chemistry"],
            condition_id=r0["condition_id"], c0_per_ml=float(r0["C0_per_mL"]),
            btec_pv=np.array([float(r["x"]) for r in btec]),
            btec_log10=np.array([float(r["value"]) for r in btec]),
            btec_censored=np.array([r["curve"] == "BTEC_ND" for r in btec]),
            rp_depth_m=np.array([float(r["x"]) for r in rp]), rp_log10=np.array([float(r["value"]) for r in rp]))
        if len(c.rp_log10) != 10 or not np.allclose(c.rp_depth_m, SEGMENT_MIDS_M, atol=1e-6):
            raise ValueError(f"column {key}: expected ten RP segments at 0.01-0.19 m")
        if all(getattr(c, k) == v for k, v in select.items()):
            out.append(c)
    return out


# Zeta potentials measured by the source at 6, 20 and 50 mM (Johnson 2018 table, shipped
# with its provenance as data/johnson2018_zeta_potentials.csv): other ionic strengths
# from the least-squares line in log10(IS) through the measured values (zeta of a
# constant-charge surface falls roughly linearly in log IS over this range).
def _zeta_lines():
    path = resources.files("foulingjax").joinpath("data/johnson2018_zeta_potentials.csv")
    with open(path) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    lines = {}
    for name in ("colloid", "glass", "quartz"):
        pts = [(math.log10(float(r["IS_mM"])), float(r[f"zeta_{name}_mV"])) for r in rows if r[f"zeta_{name}_mV"]]
        x, y = np.array(pts).T
        slope, icpt = np.polyfit(x, y, 1)
        lines[name] = (float(icpt), float(slope))
    return lines


_ZETA = None


def zeta_model(surface, ionic_strength_mM):
    """Zeta potential in mV of ``surface`` (``colloid``, ``glass``, ``quartz``) at an
    ionic strength in mM, from the measured values (see the comment above)."""
    global _ZETA
    if _ZETA is None:
        _ZETA = _zeta_lines()
    if surface not in _ZETA:
        raise ValueError(f"surface must be one of {sorted(_ZETA)}, got {surface!r}")
    if not (np.isfinite(ionic_strength_mM) and ionic_strength_mM > 0):
        raise ValueError(f"IS_mM must be a finite number > 0 (mM), got {ionic_strength_mM!r}")
    a, b = _ZETA[surface]
    return a + b * math.log10(ionic_strength_mM)


def peaked(rp_log10):
    """The interior-peak test of the IHOP records: the second segment holds more than the
    first."""
    rp = np.asarray(rp_log10)
    return bool(rp[1] > rp[0])
