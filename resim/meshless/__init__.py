"""The meshless layer: particle clouds and the discrete operators built on them.

Owns the smoothing kernel (``kernel``), clouds and their neighbour lists (``cloud``), cloud
generators (``generators``), the coefficient-independent pair geometry (``pair_geometry``),
sparsity patterns (``sparsity``), small dense linear algebra for kernels (``small_linalg``)
and the schemes that discretise ``-div(M grad p)`` on a cloud (``schemes/``).

It speaks of points, volumes, neighbours, kernels and tensor coefficients only: nothing
here knows of reservoirs, fluids or wells, and it imports nothing from the rest of resim.
"""
