"""Geometries of the published scenes as tuples of SDF walls (:mod:`foulingjax.dem.walls`).

* :func:`pore_agbangla2014`: the pore of Agbangla et al. (2014) (sec. 2.5): domain 40.32a x 24.96a x 10.24a,
  periodic in y and z, obstacles leaving a pore of width 8a (pore/particle = 4);
* :func:`throat_geometry`: the pore throat of Amir Hosseini & Tahmasebi (2023) (Table 2): a channel 100 um wide and
  40 um high, 300 um before the throat, a throat 10 um wide and 150 um long, 200 um after;
* :func:`fcc_pack_barros`: the 27-sphere pack of Barros (MSc thesis) (sec. 4.1, d = 1 cm, porosity
  0.539) as fixed sphere obstacles inside its 3.2 cm square channel (5 cm long);
* :func:`cylinder_microchannel`: the cylindrical microchannel of the JKR microchannel study (R_cyl = 125 um).

Each returns (walls, info) with info the domain extents and the quantities tests check.
"""

from __future__ import annotations

import numpy as np

from . import darcy
from .walls import Box, CylinderChannel, Plane, SphereObstacle

__all__ = ["pore_agbangla2014", "throat_geometry", "fcc_pack_barros", "cylinder_microchannel"]


def pore_agbangla2014(a=1.0, pore_start=20.16, pore_length=8.0, pore_over_particle=4.0):
    """Agbangla et al. (2014) pore (lengths in units of the particle radius ``a``). One solid box,
    periodic in y, fills y outside the pore [(W - w)/2, (W + w)/2] over
    x in [pore_start, pore_start + pore_length] (the obstacles' streamwise extent is not
    given in the text: our choice)."""
    L, W, D = 40.32 * a, 24.96 * a, 10.24 * a
    w = pore_over_particle * 2.0 * a
    y0 = 0.5 * (W + w)
    walls = (Box((pore_start * a, y0, -1e3 * a), ((pore_start + pore_length) * a, y0 + W - w, 1e3 * a),
                 periodic=(None, W, None)),)
    return walls, {"lengths": (L, W, D), "pore_width": w, "periodic": (False, True, True)}


def throat_geometry(scale=1e-6):
    """Amir Hosseini & Tahmasebi (2023) Table 2 (um, times ``scale``): x along the flow, channel y in [0, w_c],
    z in [0, h_c]; the throat is centred in y."""
    lb, la, wc, hc, wt, lt = 300.0, 200.0, 100.0, 40.0, 10.0, 150.0
    s = scale
    x0, x1 = lb * s, (lb + lt) * s
    half = 0.5 * (wc - wt) * s
    walls = (Plane((0, 0, 0), (0, 0, 1)), Plane((0, 0, hc * s), (0, 0, -1)),
             Plane((0, 0, 0), (0, 1, 0)), Plane((0, wc * s, 0), (0, -1, 0)),
             Box((x0, -1.0 * s, -1.0 * s), (x1, half, (hc + 1.0) * s)),
             Box((x0, wc * s - half, -1.0 * s), (x1, (wc + 1.0) * s, (hc + 1.0) * s)))
    return walls, {"lengths": ((lb + lt + la) * s, wc * s, hc * s), "throat_width": wt * s,
                   "throat": (x0, x1)}


def fcc_pack_barros(diameter=0.01, channel_length=0.05, pack_start=0.01):
    """Barros (MSc thesis) sphere pack in its square channel: 27 fixed spheres (the ABA layering
    of :func:`foulingjax.dem.darcy.fcc_pack_barros`) starting at x = pack_start, inside
    four side walls of the 3.2 cm channel. The shifted middle layer puts three spheres
    centred on each side wall (cut in half by it): the paper's figures are missing and the
    layer arrangement is ours; the solid volume and hence the porosity are the paper's."""
    centers, (lx, ly, lz) = darcy.fcc_pack_barros(diameter)
    centers = centers + np.array([pack_start, 0.0, 0.0])
    walls = tuple(SphereObstacle(tuple(c), 0.5 * diameter) for c in centers)
    walls += (Plane((0, 0, 0), (0, 1, 0)), Plane((0, ly, 0), (0, -1, 0)),
              Plane((0, 0, 0), (0, 0, 1)), Plane((0, 0, lz), (0, 0, -1)))
    eps = 1.0 - len(centers) * np.pi / 6.0 * diameter**3 / (lx * ly * lz)
    return walls, {"lengths": (channel_length, ly, lz), "pack": (pack_start, pack_start + lx),
                   "porosity": eps, "centers": centers}


def cylinder_microchannel(radius=125e-6, length=2e-3, center=(0.0, 0.0)):
    """The JKR microchannel study cylindrical channel along x (R_cyl = 125 um, L = 2 mm)."""
    return (CylinderChannel(radius, axis=0, center=center),), {"lengths": (length, 2 * radius, 2 * radius)}
