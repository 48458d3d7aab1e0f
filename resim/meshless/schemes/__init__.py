"""Registry of the meshless schemes for -div(M grad p).

================  =============================================  ==============
name              discretisation                                 stencil
================  =============================================  ==============
``scalar``        eq. (25), isotropic M, harmonic means          one ring
``split``         eqs. (29)-(32), spherical + deviatoric parts   two rings
``tensor``        eqs. (31)-(32) on the full tensor              two rings
``consistent``    moment-corrected transmissibilities (resim)    one ring
``conservative``  flux form on the virtual (Voronoi) faces       faces of faces
``monotone``      conservative, corrections limited (nonlinear)  faces of faces
================  =============================================  ==============
"""

from .conservative import ConservativeScheme
from .consistent import ConsistentScheme
from .monotone import MonotoneScheme
from .paper import ScalarScheme, SplitScheme, TensorScheme

SCHEMES = {cls.name: cls for cls in (ScalarScheme, SplitScheme, TensorScheme, ConsistentScheme,
                                     ConservativeScheme, MonotoneScheme)}
DEFAULT_SCHEME = "conservative"


def scheme_class(name):
    """The scheme class registered under ``name`` ("default" allowed)."""
    key = DEFAULT_SCHEME if name == "default" else name
    if key not in SCHEMES:
        raise ValueError(f"unknown scheme {name!r}; valid schemes: {', '.join(SCHEMES)} or 'default'")
    return SCHEMES[key]


__all__ = ["SCHEMES", "DEFAULT_SCHEME", "scheme_class"]
