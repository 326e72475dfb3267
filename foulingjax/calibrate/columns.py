"""Packed-bed column data (``calibration/data/johnson_columns_li.csv``) reduced to the
quantities the attachment model predicts: the breakthrough plateau C/C0 and, through
the clean-bed filtration relation, the single-collector efficiency and alpha."""

from __future__ import annotations

import numpy as np

from .datasets import Dataset

#: conditions stated by the data's source (Li et al. 2004, Environ. Sci. Technol.; header of
#: johnson_columns_li.csv), kept in one place: :mod:`foulingjax.column.curves`
from ..column.curves import (COLLECTOR_DIAMETER, COLUMN_LENGTH, HAMAKER, PARTICLE_DENSITY, POROSITY,  # noqa: E402,F401
                             TEMPERATURE, VISCOSITY)
PLATEAU_PV = (1.5, 2.9)  # injection lasts 3 PV; the plateau window excludes the front


def plateau(ds: Dataset, condition_id):
    """(median log10 C/C0 over the plateau window, its standard error from the
    scatter of the points, number of points). Non-detects are excluded."""
    c = ds.columns
    m = (c["condition_id"] == condition_id) & (c["curve"] == "BTEC")
    x, v = c["x"][m], c["value"][m]
    w = (x > PLATEAU_PV[0]) & (x < PLATEAU_PV[1])
    if not np.any(w):
        raise ValueError(f"{condition_id}: no breakthrough points in {PLATEAU_PV} PV")
    vals = v[w]
    se = np.std(vals, ddof=1) / np.sqrt(vals.size) if vals.size > 1 else np.nan
    return float(np.median(vals)), float(se), int(vals.size)


def conditions(ds: Dataset, **select):
    """Condition ids (and their medium, colloid diameter, velocity, IS) matching
    ``select`` (e.g. medium="glass", chemistry="unfavorable")."""
    c = ds.columns
    m = np.ones(len(ds), bool)
    for k, v in select.items():
        m &= c[k] == v
    out = []
    for cid in np.unique(c["condition_id"][m]):
        i = np.flatnonzero(c["condition_id"] == cid)[0]
        out.append({"condition_id": str(cid), "medium": str(c["medium"][i]),
                    "colloid_um": float(c["colloid_um"][i]), "velocity_mday": float(c["velocity_mday"][i]),
                    "IS_mM": float(c["IS_mM"][i]), "chemistry": str(c["chemistry"][i])})
    return out
