"""Statistical encodings of a segment (Sec. III-B of Pais et al.).

* :mod:`lfdpipe.models.gmr` — Gaussian Mixture Regression over plain arrays, and
  :func:`~lfdpipe.models.gmr.fit_gmm` (EM, canonical component order); used for the force
  profile F(x) and the stiffness profile λ(x).
* :mod:`lfdpipe.models.seds` — :class:`~lfdpipe.models.seds.SEDS`, the stable motion model
  ẋ = f(x) (Khansari-Zadeh & Billard 2011).
* :mod:`lfdpipe.models.cds` — :class:`~lfdpipe.models.cds.CDS`, coupled dynamical systems:
  orientation follows position (Shukla & Billard 2012; Pais et al. Alg. 2).
* :mod:`lfdpipe.models.profile` — :class:`~lfdpipe.models.profile.GMRProfile`, y(x) by GMR:
  the force and stiffness profiles.
* :mod:`lfdpipe.models.coupling` — :class:`~lfdpipe.models.coupling.PassiveCoupling`, the
  passive arm's force and stiffness given the active arm's force (Pais & Billard 2014).

scikit-learn is imported by the submodules only, so importing this package stays cheap.
"""

from __future__ import annotations

__all__ = ["CDS", "GMRProfile", "PassiveCoupling", "SEDS", "StabilityError", "StabilityReport", "fit_gmm"]


def __getattr__(name: str):
    if name == "CDS":
        from lfdpipe.models.cds import CDS
        return CDS
    if name == "GMRProfile":
        from lfdpipe.models.profile import GMRProfile
        return GMRProfile
    if name == "PassiveCoupling":
        from lfdpipe.models.coupling import PassiveCoupling
        return PassiveCoupling
    if name in ("SEDS", "StabilityError", "StabilityReport"):
        from lfdpipe.models import seds
        return getattr(seds, name)
    if name == "fit_gmm":
        from lfdpipe.models.gmr import fit_gmm
        return fit_gmm
    raise AttributeError(f"module 'lfdpipe.models' has no attribute {name!r}")
