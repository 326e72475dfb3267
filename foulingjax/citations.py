"""The papers behind the formulas a computation used (``foulingjax.citation(model)``)."""

from __future__ import annotations

REFERENCES = {
    "hamaker": "H. C. Hamaker, Physica 4 (1937) 1058-1072 (sphere-plate and sphere-sphere London-van der Waals energy).",
    "gregory": "J. Gregory, J. Colloid Interface Sci. 83 (1981) 138-145 (retarded vdW); Henry's perspective form with the "
               "extra 5 pi h^3/(4.9 lambda R^2) term as in Henry et al. / Code_Saturne.",
    "gregory-1981": "J. Gregory, J. Colloid Interface Sci. 83 (1981) 138-145 (retarded vdW, textbook form).",
    "czarnecki": "J. Czarnecki, J. Colloid Interface Sci. 72 (1979) 361-362 (retarded sphere-plate vdW at large "
                 "separations), as quoted in Henry's perspective.",
    "lsa": "J. Gregory, J. Colloid Interface Sci. 51 (1975) 44-51 (linear superposition approximation).",
    "hhf": "R. Hogg, T. W. Healy, D. W. Fuerstenau, Trans. Faraday Soc. 62 (1966) 1638-1651 (constant potential).",
    "bell": "G. M. Bell, S. Levine, L. N. McCartney, J. Colloid Interface Sci. 33 (1970) 335-359.",
    "ohshima": "H. Ohshima, T. W. Healy, L. R. White, J. Colloid Interface Sci. 90 (1982) 17-26 (effective "
               "surface potential of a sphere).",
    "born": "E. Ruckenstein, D. C. Prieve, AIChE J. 22 (1976) 276-283 (Born repulsion, sphere-plate).",
    "roughness": "C. Henry, J.-P. Minier, G. Lefevre, O. Hurisse, Langmuir 27 (2011) 4603-4612 (asperity model, "
                 "S_eff, Poisson count, additivity); Henry's perspective.",
    "derjaguin": "B. V. Derjaguin, Kolloid-Z. 69 (1934) 155-164.",
}


def citation(model=None, rough=False):
    """Reference strings for the laws of a :class:`~foulingjax.DLVOModel` (and the
    roughness model when ``rough``)."""
    from .interactions.dlvo import DLVOModel

    model = DLVOModel() if model is None else model
    keys = []
    if model.vdw == "gregory-czarnecki":
        keys += ["gregory", "czarnecki"]
    else:
        keys.append(model.vdw)
    if model.edl == "bell-ohshima":
        keys += ["bell", "ohshima"]
    else:
        keys.append(model.edl)
    if model.edl in ("lsa", "hhf"):
        keys.append("derjaguin")
    if model.born:
        keys.append("born")
    if rough:
        keys.append("roughness")
    return [REFERENCES[k] for k in keys]
