"""Values of a function tabulated on a uniform grid, for numba kernels."""

import numba


@numba.njit(cache=True)
def table_lookup(s, table_s, table_v):
    """Value at ``s`` of the table (table_s (K,) uniform, table_v (K,)), clamped.

    Linear interpolation between the grid points; table_v[0] below table_s[0] and
    table_v[K - 1] above table_s[K - 1]. Scalar in, scalar out.
    """
    n = table_s.shape[0]
    position = (s - table_s[0]) / (table_s[n - 1] - table_s[0]) * (n - 1)
    if position <= 0.0:
        return table_v[0]
    if position >= n - 1:
        return table_v[n - 1]
    k = int(position)
    w = position - k
    return (1.0 - w) * table_v[k] + w * table_v[k + 1]
