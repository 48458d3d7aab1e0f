"""Slow dense numpy twins of resim's numba kernels, written from the paper's formulas.

Everything here works on dense (N, N) arrays and is meant for clouds of a few
hundred particles. Conventions (../shared/NUMERICS.md): x_IJ = r_J - r_I and
grad W_IJ is the gradient with respect to r_I of W(|r_I - r_J|, h), i.e.
``W'(r) (r_I - r_J) / r``; the kernel is the cubic spline of eq. (10) with
Xi = 2/3, 10/(7 pi), 1/pi.

None of these functions import resim's kernels: they are the independent side
of the comparisons in the tests.
"""

import math

import numpy as np

XI = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}


def spline(z):
    """f(z) of eq. (10), vectorised."""
    z = np.asarray(z, dtype=float)
    inner = 1.0 - 1.5 * z**2 + 0.75 * z**3
    outer = 0.25 * np.clip(2.0 - z, 0.0, None) ** 3
    return np.where(z <= 1.0, inner, outer)


def spline_slope(z):
    """f'(z), vectorised (zero beyond z = 2)."""
    z = np.asarray(z, dtype=float)
    inner = -3.0 * z + 2.25 * z**2
    outer = -0.75 * np.clip(2.0 - z, 0.0, None) ** 2
    return np.where(z <= 1.0, inner, outer)


def kernel(r, h, d):
    """W(r, h) of eq. (10) [1/m**d]."""
    return XI[d] / h**d * spline(np.asarray(r) / h)


def kernel_derivative(r, h, d):
    """dW/dr [1/m**(d+1)]."""
    return XI[d] / h ** (d + 1) * spline_slope(np.asarray(r) / h)


def dense_geometry(points, volumes, h):
    """Dense versions of the pair geometry (eqs. (4)-(9)).

    Returns a dict with
      X (N, N, d): x_IJ = r_J - r_I;  near (N, N): J a neighbour of I (0 < r < 2h);
      gradW (N, N, d): grad W_IJ;  A (N, d, d): sum_J V_J x_IJ^a gradW_IJ^b  (eq. 6);
      Ainv (N, d, d);  N (N, d): sum_J V_J grad W_IJ  (eq. 4);
      G (N, N, d): V_J A_I^-1 grad W_IJ (corrected gradient weights, eq. 5-6);
      B (N, N): V_J x_IJ . grad W_IJ / |x_IJ|**2  (the Brookshaw pair weight of eq. 2/25);
      tau (N,): tr(A_I^-1) / d.
    """
    n, d = points.shape
    X = points[None, :, :] - points[:, None, :]
    r = np.linalg.norm(X, axis=2)
    near = (r > 0) & (r < 2.0 * h)
    safe = np.where(r > 0, r, 1.0)
    slope = np.where(near, kernel_derivative(r, h, d), 0.0)
    gradW = slope[:, :, None] * (-X) / safe[:, :, None]
    V = volumes[None, :, None]
    A = np.einsum("ija,ijb->iab", V * X, gradW)
    Ainv = np.linalg.inv(A)
    kernel_sum = (V * gradW).sum(axis=1)
    G = np.einsum("iab,ijb->ija", Ainv, V * gradW)
    B = volumes[None, :] * np.where(near, np.einsum("ija,ija->ij", X, gradW) / safe**2, 0.0)
    tau = np.trace(Ainv, axis1=1, axis2=2) / d
    return dict(X=X, near=near, gradW=gradW, A=A, Ainv=Ainv, N=kernel_sum, G=G, B=B, tau=tau)


def difference_matrix(weights):
    """(N, N) matrix of p -> sum_J w_IJ (p_J - p_I) for dense weights w (N, N)."""
    matrix = weights.copy()
    np.fill_diagonal(matrix, 0.0)
    matrix[np.diag_indices_from(matrix)] = -matrix.sum(axis=1)
    return matrix


def gradient_matrices(geometry):
    """[G_a (N, N)]: the corrected gradient of eq. (5), <d_a p>_I = (G_a p)_I."""
    G = geometry["G"]
    return [difference_matrix(G[:, :, a]) for a in range(G.shape[2])]


def scalar_pair_means(m, interface=None):
    """(N, N) m_eff of eq. (24), m_I m_J / (m_I + m_J), with the interface rule of resim.

    A pair with one interface particle lies in the other particle's material: m_eff = m_other/2;
    two interface particles: (m_I + m_J)/4.
    """
    m_eff = m[:, None] * m[None, :] / (m[:, None] + m[None, :])
    if interface is not None:
        i_side, j_side = interface[:, None], interface[None, :]
        m_eff = np.where(i_side & ~j_side, 0.5 * m[None, :], m_eff)
        m_eff = np.where(j_side & ~i_side, 0.5 * m[:, None], m_eff)
        m_eff = np.where(i_side & j_side, 0.25 * (m[:, None] + m[None, :]), m_eff)
    return m_eff


def brookshaw_operator(geometry, mobility, interface=None):
    """Dense L of eq. (25) for a scalar mobility m (N,).

    L p_I = 4 tau_I sum_J V_J m_eff (p_J - p_I) x.gradW/|x|^2
            - 2 tau_I (sum_J V_J m_I (p_J - p_I) grad*W) . N_I.
    """
    m = np.asarray(mobility, dtype=float)
    tau, B, G, kernel_sum = geometry["tau"], geometry["B"], geometry["G"], geometry["N"]
    m_eff = scalar_pair_means(m, interface)
    spherical = 4.0 * tau[:, None] * m_eff * B
    projection = np.einsum("ija,ia->ij", G, kernel_sum)
    correction = -2.0 * tau[:, None] * m[:, None] * projection
    return difference_matrix(spherical + correction)


def gradient_product_operator(geometry, tensor):
    """Dense L of eqs. (31)-(32): <div(M <grad p>)> = sum_ab G_a diag(M_ab) G_b."""
    grads = gradient_matrices(geometry)
    d = len(grads)
    total = np.zeros_like(grads[0])
    for a in range(d):
        for b in range(d):
            total += grads[a] @ (tensor[:, a, b][:, None] * grads[b])
    return total


def paper_matrix(name, geometry, tensor, flux_rows=(), normals=None, area_per_volume=None,
                 interface=None):
    """Dense S = -L of scheme ``scalar`` (25), ``split`` (29)-(32) or ``tensor`` (31)-(32).

    Rows listed in flux_rows become -(A/V) n^T M <grad p>, the prescribed-flux rows.
    """
    d = tensor.shape[1]
    if name == "scalar":
        S = -brookshaw_operator(geometry, tensor[:, 0, 0], interface)
    elif name == "split":
        spherical = np.trace(tensor, axis1=1, axis2=2) / d
        deviatoric = tensor - spherical[:, None, None] * np.eye(d)
        S = -brookshaw_operator(geometry, spherical, interface) \
            - gradient_product_operator(geometry, deviatoric)
    elif name == "tensor":
        S = -gradient_product_operator(geometry, tensor)
    else:
        raise KeyError(name)
    grads = gradient_matrices(geometry)
    for i in flux_rows:
        row = np.zeros(S.shape[1])
        for a in range(d):
            for b in range(d):
                row += normals[i, a] * tensor[i, a, b] * grads[b][i]
        S[i] = -area_per_volume[i] * row
    return S


def _quadratic_basis(xi):
    """Rows [xi_a, xi_a xi_b (a <= b)] for xi (k, d)."""
    d = xi.shape[1]
    columns = [xi[:, a] for a in range(d)]
    columns += [xi[:, a] * xi[:, b] for a in range(d) for b in range(a, d)]
    return np.column_stack(columns)


def pair_tensor(m_i, m_j, interface_i=False, interface_j=False, smooth=2.0, jump=4.0):
    """Pair tensor: arithmetic mean for contrast c <= smooth, harmonic 2 (M_I^-1 + M_J^-1)^-1
    for c >= jump, blended linearly in ln c between, with
    c = max(tr(M_I^-1 M_J), tr(M_J^-1 M_I)) / d; across an interface particle the other
    particle's M (both: their mean)."""
    if interface_i and not interface_j:
        return m_j
    if interface_j and not interface_i:
        return m_i
    if interface_i and interface_j:
        return 0.5 * (m_i + m_j)
    d = m_i.shape[0]
    contrast = max(np.trace(np.linalg.solve(m_i, m_j)), np.trace(np.linalg.solve(m_j, m_i))) / d
    arithmetic = 0.5 * (m_i + m_j)
    harmonic = 2.0 * np.linalg.inv(np.linalg.inv(m_i) + np.linalg.inv(m_j))
    weight = np.clip(np.log(contrast / smooth) / np.log(jump / smooth), 0.0, 1.0)
    return weight * harmonic + (1.0 - weight) * arithmetic


def consistent_matrix(points, volumes, h, tensor, first_moment=None, interface=None):
    """Dense S of the moment-corrected scheme, solving each particle's moment system.

    T_IJ = w_IJ phi_I(xi_IJ), w = V_J F_IJ, phi_I a polynomial in xi = x/h without a constant
    term, fixed by sum_J T_IJ xi_IJ h = b_I and 1/2 sum_J T_IJ xi xi^T h^2 = M_IJ
    (per-pair targets enter linearly). S = -(sum_J T_IJ (p_J - p_I)).
    """
    n, d = points.shape
    geometry = dense_geometry(points, volumes, h)
    X, near = geometry["X"], geometry["near"]
    r = np.linalg.norm(X, axis=2)
    F = np.where(near, -kernel_derivative(r, h, d) / np.where(r > 0, r, 1.0), 0.0)
    first_moment = np.zeros((n, d)) if first_moment is None else first_moment
    interface = np.zeros(n, bool) if interface is None else interface
    pairs = [(a, b) for a in range(d) for b in range(a, d)]
    T = np.zeros((n, n))
    for i in range(n):
        js = np.flatnonzero(near[i])
        xi = X[i, js] / h
        w = volumes[js] * F[i, js]
        basis = _quadratic_basis(xi)
        constraints = basis.copy()
        constraints[:, d:] *= 0.5
        Q = (constraints * (w * h * h)[:, None]).T @ basis  # sum_J w h^2 c_J b_J^T
        for k, j in enumerate(js):
            pair = pair_tensor(tensor[i], tensor[j], interface[i], interface[j])
            target = np.concatenate([h * first_moment[i], [pair[a, b] for a, b in pairs]])
            T[i, j] = w[k] * basis[k] @ np.linalg.solve(Q, target)
    return -difference_matrix(T), T


# ---------------------------------------------------------------- the conservative scheme

def voronoi_faces(points, lower, upper):
    """Voronoi cells of ``points`` (N, d) clipped to the box, each cell the intersection of
    the half-spaces nearer to its particle than to every other one and of the box sides
    (scipy.spatial.HalfspaceIntersection, then ConvexHull of its vertices: every hull facet
    belongs to one bisector or one side). Returns dict left, right (F,), area (F, d) from left
    to right, centroid (F, d), volumes (N,), boundary (N, d): each cell's outward side area
    vectors summed."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    n, d = points.shape
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    size = float((upper - lower).max())
    sides = np.vstack([np.hstack([-np.eye(d), lower[:, None]]),
                       np.hstack([np.eye(d), -upper[:, None]])])      # n.x + c <= 0
    pieces = {}
    volumes, boundary = np.zeros(n), np.zeros((n, d))
    centre_of_box = 0.5 * (lower + upper)
    for i in range(n):
        others = np.delete(np.arange(n), i)
        normals = points[others] - points[i]
        offsets = -0.5 * (np.sum(points[others] ** 2, axis=1) - np.sum(points[i] ** 2))
        halfspaces = np.vstack([np.hstack([normals, offsets[:, None]]), sides])
        inside = points[i] + 1e-7 * (centre_of_box - points[i])
        vertices = HalfspaceIntersection(halfspaces, inside).intersections
        hull = ConvexHull(vertices)
        volumes[i] = hull.volume
        norms = np.linalg.norm(halfspaces[:, :d], axis=1)
        unit, shift = halfspaces[:, :d] / norms[:, None], halfspaces[:, d] / norms
        for simplex, equation in zip(hull.simplices, hull.equations):
            corners = vertices[simplex]
            if d == 2:
                measure = float(np.linalg.norm(corners[1] - corners[0]))
            else:
                measure = 0.5 * float(np.linalg.norm(np.cross(corners[1] - corners[0],
                                                              corners[2] - corners[0])))
            if measure == 0.0:
                continue
            match = np.flatnonzero((unit @ equation[:d] > 1 - 1e-9)
                                   & (np.abs(shift - equation[d]) < 1e-9 * size))
            owner = int(match[0])
            if owner >= n - 1:                        # a box side
                boundary[i] += measure * equation[:d]
                continue
            j = int(others[owner])
            area, moment = pieces.get((i, j), (0.0, np.zeros(d)))
            pieces[(i, j)] = (area + measure, moment + measure * corners.mean(axis=0))
    faces = {"left": [], "right": [], "area": [], "centroid": []}
    for (i, j), (area, moment) in sorted(pieces.items()):
        if i > j or area < 1e-10 * size ** (d - 1):
            continue
        normal = (points[j] - points[i]) / np.linalg.norm(points[j] - points[i])
        faces["left"].append(i)
        faces["right"].append(j)
        faces["area"].append(area * normal)
        faces["centroid"].append(moment / area)
    out = {key: np.array(value) for key, value in faces.items()}
    out["volumes"], out["boundary"] = volumes, boundary
    return out


def conservative_matrix(points, faces, tensor, interface=None, smooth=2.0, shift_limit=0.5):
    """Dense S (N, N) of the conservative scheme on ``faces`` (:func:`voronoi_faces`), written
    from its definition: per face F_ab = tau (p_a - p_b) - t_perp . G, t = M_s A,
    tau = t.A/(A.r), G the weighted least-squares gradients (weights |A|/|r|) of the sides
    compatible with M_s, M_s the pair tensor moved to the face centroid with the gradient of
    M where M is smooth; S_I = (sum of I's outflows) / V_I."""
    n, d = points.shape
    interface = np.zeros(n, bool) if interface is None else interface
    left, right, area, centroid = faces["left"], faces["right"], faces["area"], faces["centroid"]
    neighbours = [[] for _ in range(n)]
    for a, b, vector in zip(left, right, area):
        weight = np.linalg.norm(vector) / np.linalg.norm(points[b] - points[a])
        neighbours[a].append((b, weight))
        neighbours[b].append((a, weight))

    def contrast(m_i, m_j):
        return max(np.trace(np.linalg.solve(m_i, m_j)), np.trace(np.linalg.solve(m_j, m_i))) / d

    def least_squares(i, keep):
        chosen = [(k, w) for k, w in neighbours[i] if keep(k)]
        matrix = sum(w * np.outer(points[k] - points[i], points[k] - points[i]) for k, w in chosen)
        if len(chosen) < d or np.linalg.cond(matrix) > 1e12:
            return None
        inverse = np.linalg.inv(matrix)
        return {k: w * inverse @ (points[k] - points[i]) for k, w in chosen}

    compatible = [least_squares(i, lambda k, i=i: interface[k]
                                or contrast(tensor[i], tensor[k]) <= smooth) for i in range(n)]
    full = [least_squares(i, lambda k: True) for i in range(n)]
    compatible = [c if c is not None else f for c, f in zip(compatible, full)]
    smooth_at = [not interface[i] and all(not interface[k] and contrast(tensor[i], tensor[k]) <= smooth
                                          for k, _ in neighbours[i]) for i in range(n)]
    tensor_gradient = [sum(np.einsum("c,ab->cab", c, tensor[k] - tensor[i]) for k, c in full[i].items())
                       for i in range(n)]
    S = np.zeros((n, n))
    for a, b, vector, centre in zip(left, right, area, centroid):
        pair = pair_tensor(tensor[a], tensor[b], interface[a], interface[b])
        sides = []
        for i in (a, b):
            sides.append(contrast(tensor[i], pair) <= smooth)
        if smooth_at[a] and smooth_at[b]:
            offset = centre - 0.5 * (points[a] + points[b])
            shift = np.einsum("cab,c->ab", 0.5 * (tensor_gradient[a] + tensor_gradient[b]), offset)
            ratio = np.linalg.norm(shift) / np.linalg.norm(pair)
            pair = pair + shift * min(1.0, shift_limit / ratio if ratio > 0 else 1.0)
        t = pair @ vector
        r = points[b] - points[a]
        tau = t @ vector / (vector @ r)
        perp = t - tau * r
        row = np.zeros(n)
        row[a] += tau
        row[b] -= tau
        weights = (1.0, 0.0) if sides == [True, False] else (0.0, 1.0) if sides == [False, True] \
            else (0.5, 0.5)
        for owner, weight in zip((a, b), weights):
            for k, c in compatible[owner].items():
                row[k] -= weight * perp @ c
                row[owner] += weight * perp @ c
        S[a] += row / faces["volumes"][a]
        S[b] -= row / faces["volumes"][b]
    return S
