"""Grain outlines (2D polygons) and their lift to a 3D convex point cloud (Mohamed et al. 2021, Section 2.3).

The paper builds its three Toyoura polyhedra from a micrograph (Fig. 2): a 2D outline gives the two largest
principal dimensions L1 ≥ L2 and the third, missing in the image, is assumed ``L3 = 0.75 L2``.

Contract (polygons are arrays [n, 2] of (x, y), any length unit, counter-clockwise after validation, the
closing point not repeated):

``read_polygon_csv(path)``        -> [n, 2]   x, y columns; header optional; ``#`` lines skipped
``outline_from_image(path, t)``   -> [n, 2]   boundary of the one grain of a binary or greyscale image (pixels,
                                              y up)
``validate(polygon, source)``     -> [n, 2]   ≥ 3 distinct points, non-zero area, not self-intersecting, CCW
``aspect_ratio_2d(polygon)``      -> float    L1 / L2 of the outline (see :func:`principal_dimensions_2d`)
``concavity_depth(polygon)``      -> float    (hull area − area) / hull perimeter: mean depth of the concavities
``lift(polygon, l3_over_l2, n_vertices, seed)`` -> [m, 3] points whose convex hull is the 3D grain core

Every bad input raises ValueError with one line naming the file (or ``source``) and the problem.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


# ---------------------------------------------------------------------------------------------------
# polygon geometry
# ---------------------------------------------------------------------------------------------------

def signed_area(polygon) -> float:
    """Shoelace area, positive for a counter-clockwise polygon [n, 2]."""
    p = np.asarray(polygon, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def area_moments(polygon) -> tuple[float, np.ndarray, np.ndarray]:
    """(area, centroid [2], central second moment [2, 2] = ∫ (x − c)(x − c)ᵀ dA) of a simple polygon,
    exact (Green's theorem over the edges)."""
    p = np.asarray(polygon, dtype=np.float64)
    o = p.mean(axis=0)
    x, y = (p - o).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * c.sum()
    cx = ((x + xn) * c).sum() / (6 * a)
    cy = ((y + yn) * c).sum() / (6 * a)
    sxx = ((x * x + x * xn + xn * xn) * c).sum() / 12
    syy = ((y * y + y * yn + yn * yn) * c).sum() / 12
    sxy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * c).sum() / 24
    J = np.array([[sxx, sxy], [sxy, syy]]) - a * np.outer([cx, cy], [cx, cy])
    if a < 0:  # clockwise: every integral changed sign
        a, J = -a, -J
    return float(a), np.array([cx, cy]) + o, J


def principal_axes_2d(polygon) -> tuple[np.ndarray, np.ndarray]:
    """(centroid [2], R [2, 2]) with the columns of R the principal axes of the area's second moment: column
    0 the axis of elongation (largest ∫ x² dA), R a rotation (det +1), signs fixed (the larger component
    of column 0 positive)."""
    _, c, J = area_moments(polygon)
    w, E = np.linalg.eigh(J)
    e1 = E[:, 1]
    if e1[np.argmax(np.abs(e1))] < 0:
        e1 = -e1
    R = np.column_stack([e1, [-e1[1], e1[0]]])
    return c, R


def align(polygon) -> np.ndarray:
    """The polygon in its principal frame: area centroid at the origin, elongation axis on x."""
    c, R = principal_axes_2d(polygon)
    return (np.asarray(polygon, dtype=np.float64) - c) @ R


def principal_dimensions_2d(polygon) -> tuple[float, float]:
    """(L1, L2), L1 ≥ L2: widths of the outline along the principal axes of its area's second moment.

    This is the 2D reading of the paper's definition (Section 2.3: "the ratio between the largest and the
    middle principal dimensions") applied to the micrograph outline, and the same definition the 3D
    descriptors use (widths of the body along its principal inertia axes)."""
    q = align(polygon)
    w = np.ptp(q, axis=0)
    return float(w.max()), float(w.min())


def aspect_ratio_2d(polygon) -> float:
    """L1 / L2 of a 2D outline: the ratio of its widths along the principal axes of the area's second moment
    (largest over smallest), as the paper measures the micrograph grains of Fig. 2 (Table 1, first column)."""
    L1, L2 = principal_dimensions_2d(polygon)
    return L1 / L2


def hull_2d(polygon) -> np.ndarray:
    """Convex hull of the polygon's points [h, 2], counter-clockwise, strictly convex (collinear points
    dropped), starting at the hull vertex of smallest index."""
    from scipy.spatial import ConvexHull

    p = np.asarray(polygon, dtype=np.float64)
    idx = ConvexHull(p).vertices  # counter-clockwise in 2D
    k = int(np.argmin(idx))
    return p[np.roll(idx, -k)]


def concavity_depth(polygon) -> float:
    """(hull area − area) / hull perimeter: the mean depth of the outline's concavities, in its length unit
    (0 for a convex outline). The paper quotes Liu & Yang's 2D convexity, area / hull area (0.937 for
    Toyoura sand); :func:`convexity` gives that ratio."""
    h = hull_2d(polygon)
    perim = float(np.linalg.norm(np.roll(h, -1, axis=0) - h, axis=1).sum())
    return max(0.0, abs(signed_area(h)) - abs(signed_area(polygon))) / perim


def convexity(polygon) -> float:
    """Liu & Yang's 2D convexity: area / area of the convex hull (1 for a convex outline)."""
    return abs(signed_area(polygon)) / abs(signed_area(hull_2d(polygon)))


def scale_x(polygon, factor: float) -> np.ndarray:
    """The polygon stretched by ``factor`` along x (about x = 0)."""
    q = np.array(polygon, dtype=np.float64)
    q[:, 0] *= factor
    return q


# ---------------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------------

def _crossing(p, q, a, b, eps):
    """Do the segments p→q and a→b (arrays [k, 2] broadcast) intersect or touch?"""
    def orient(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0])

    d1, d2 = orient(a, b, p), orient(a, b, q)
    d3, d4 = orient(p, q, a), orient(p, q, b)
    proper = (((d1 > eps) & (d2 < -eps)) | ((d1 < -eps) & (d2 > eps))) & \
             (((d3 > eps) & (d4 < -eps)) | ((d3 < -eps) & (d4 > eps)))

    def on(o, u, x, d):  # x collinear with o→u and within its bounding box
        return (np.abs(d) <= eps) & (np.minimum(o[..., 0], u[..., 0]) - 1e-12 <= x[..., 0]) & \
            (x[..., 0] <= np.maximum(o[..., 0], u[..., 0]) + 1e-12) & \
            (np.minimum(o[..., 1], u[..., 1]) - 1e-12 <= x[..., 1]) & \
            (x[..., 1] <= np.maximum(o[..., 1], u[..., 1]) + 1e-12)

    return proper | on(a, b, p, d1) | on(a, b, q, d2) | on(p, q, a, d3) | on(p, q, b, d4)


def self_intersection(polygon) -> tuple[int, int] | None:
    """First pair (i, j) of non-adjacent edges (edge i runs from point i to point i+1) that cross or touch,
    or None for a simple polygon. O(n²), in blocks."""
    p = np.asarray(polygon, dtype=np.float64)
    n = p.shape[0]
    if n < 4:
        return None
    q = np.roll(p, -1, axis=0)
    scale = float(np.ptp(p, axis=0).max())
    eps = 1e-12 * scale * scale
    idx = np.arange(n)
    for s in range(0, n, 256):
        i = idx[s:s + 256, None]
        hit = _crossing(p[i], q[i], p[None, :], q[None, :], eps)
        gap = (idx[None, :] - i) % n
        hit &= (gap > 1) & (gap < n - 1)  # not the same edge, not neighbours (they share a point)
        hit &= idx[None, :] > i  # each pair once
        if hit.any():
            a, b = np.argwhere(hit)[0]
            return int(s + a), int(b)
    return None


def validate(polygon, source: str = "outline") -> np.ndarray:
    """A checked copy [n, 2] of ``polygon``: finite, consecutive duplicates and the closing point dropped, at
    least 3 distinct points, non-zero area, not self-intersecting; returned counter-clockwise.
    ValueError (one line, naming ``source``) otherwise."""
    try:
        p = np.asarray(polygon, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{source}: the outline must be an [n, 2] array of numbers") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{source}: the outline has shape {p.shape}; it must be [n, 2] (x, y)")
    if not np.all(np.isfinite(p)):
        k = int(np.argwhere(~np.isfinite(p))[0, 0])
        raise ValueError(f"{source}: point {k + 1} is not finite ({p[k, 0]!r}, {p[k, 1]!r})")
    if p.shape[0]:
        keep = np.any(p != np.roll(p, 1, axis=0), axis=1)  # drop repeats of the previous point (cyclic)
        if not keep.any():
            keep[0] = True
        p = p[keep]
    distinct = np.unique(p, axis=0).shape[0] if p.shape[0] else 0
    if distinct < 3:
        raise ValueError(f"{source}: the outline has {distinct} distinct point(s); it needs at least 3")
    a = signed_area(p)
    scale = float(np.ptp(p, axis=0).max())
    sv = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    if sv[1] <= 1e-12 * sv[0]:
        raise ValueError(f"{source}: the outline has zero area (its {p.shape[0]} points are collinear)")
    hit = self_intersection(p)
    if hit is None and abs(a) <= 1e-12 * scale * scale:
        raise ValueError(f"{source}: the outline has zero area")
    if hit is not None:
        i, j = hit
        n = p.shape[0]
        raise ValueError(f"{source}: the outline intersects itself (edge {i + 1}-{(i + 1) % n + 1} meets edge "
                         f"{j + 1}-{(j + 1) % n + 1}); the points must run once around the grain")
    return p if a > 0 else p[::-1].copy()


# ---------------------------------------------------------------------------------------------------
# readers
# ---------------------------------------------------------------------------------------------------

def read_polygon_csv(path) -> np.ndarray:
    """The outline in a CSV file: one point per line, columns ``x`` and ``y`` (a header naming them is
    optional; without one the first two columns are x, y); empty lines and lines starting with ``#`` are
    skipped; separators: comma, semicolon, tab or spaces. Returns the validated polygon [n, 2]."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text (CSV) file") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read the outline ({e.strerror or e})") from None
    rows, ix, iy, header = [], 0, 1, None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        for sep in (",", ";", "\t"):
            if sep in line:
                cells = [c.strip() for c in line.split(sep)]
                break
        else:
            cells = line.split()
        if header is None and not rows:
            try:
                [float(c) for c in cells[:2]]
            except ValueError:
                header = [c.strip().strip('"').lower() for c in cells]
                if "x" in header and "y" in header:
                    ix, iy = header.index("x"), header.index("y")
                elif len(header) < 2:
                    raise ValueError(f"{path}: line {lineno}: the header must name the columns x and y") from None
                continue
        if len(cells) <= max(ix, iy):
            raise ValueError(f"{path}: line {lineno}: {len(cells)} column(s); expected x and y")
        try:
            rows.append((float(cells[ix]), float(cells[iy])))
        except ValueError:
            raise ValueError(f"{path}: line {lineno}: {raw.strip()!r}: x and y must be numbers") from None
    if not rows:
        raise ValueError(f"{path}: no points (expected lines of x, y)")
    return validate(np.array(rows), str(path))


def outline_from_image(path, threshold: float | None = None) -> np.ndarray:
    """Boundary polygon [n, 2] (pixel units, x to the right, y up) of the one grain in an image file.

    The image (binary, greyscale or colour, read with scikit-image) is thresholded at ``threshold`` (a grey
    level in the image's own units; default Otsu's threshold). The grain is the class that covers less of
    the image border (so dark-on-light and light-on-dark both work); holes in it are filled. Of its
    8-connected components the largest is the grain; components smaller than a quarter of it are dust and
    ignored, a second one at least that large means several grains (an error: crop the image). The
    boundary is traced with ``skimage.measure.find_contours`` at the half level and simplified with
    Douglas–Peucker at a tolerance of half a pixel."""
    from scipy import ndimage
    from skimage import filters, io, measure

    path = Path(path)
    import warnings

    try:
        with warnings.catch_warnings():  # imageio tries (deprecated) plugins on a file it cannot identify
            warnings.simplefilter("ignore")
            img = np.asarray(io.imread(str(path)))
    except FileNotFoundError:
        raise ValueError(f"{path}: no such image file") from None
    except Exception as e:  # PIL / imageio / tifffile raise many types for a corrupt file
        reason = (str(e).splitlines() or [type(e).__name__])[0]
        raise ValueError(f"{path}: cannot read the image ({reason})") from None
    if img.dtype == bool:
        img = img.astype(np.uint8)
    if img.ndim == 3 and img.shape[-1] in (3, 4):
        grey = img[..., :3].astype(np.float64) @ np.array([0.2125, 0.7154, 0.0721])
    elif img.ndim == 3 and img.shape[-1] == 1:
        grey = img[..., 0].astype(np.float64)
    elif img.ndim == 2:
        grey = img.astype(np.float64)
    else:
        raise ValueError(f"{path}: image of shape {img.shape}; expected one 2D picture (grey or colour)")
    if grey.size == 0 or min(grey.shape) < 3:
        size = f"{grey.shape[0]} x {grey.shape[1] if grey.ndim > 1 else 0}"
        raise ValueError(f"{path}: the image is empty ({size} pixels)")
    lo, hi = float(grey.min()), float(grey.max())
    if not hi > lo:
        raise ValueError(f"{path}: the image is uniform (grey level {lo:g} everywhere); no grain to trace")
    if threshold is None:
        t = float(filters.threshold_otsu(grey))
    else:
        t = float(threshold)
        if not lo <= t < hi:
            raise ValueError(f"{path}: threshold = {threshold!r}: must be in [{lo:g}, {hi:g}) (the image's grey "
                             "levels)")
    mask = grey > t
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    if border.mean() > 0.5:  # the bright class is the background: the grain is dark
        mask = ~mask
    labels = measure.label(mask, connectivity=2)
    sizes = np.bincount(labels.ravel())[1:]
    if sizes.size == 0:
        raise ValueError(f"{path}: no grain found (nothing on the other side of the threshold {t:g})")
    order = np.argsort(sizes)[::-1]
    big = int(sizes[order[0]])
    if sizes.size > 1 and sizes[order[1]] >= 0.25 * big:
        k = int(np.count_nonzero(sizes >= 0.25 * big))
        raise ValueError(f"{path}: {k} grains of similar size ({big} and {int(sizes[order[1]])} pixels); the image "
                         "must show one grain (crop it)")
    if big < 20:
        raise ValueError(f"{path}: the grain covers only {big} pixel(s); at least 20 are needed to trace it")
    grain = ndimage.binary_fill_holes(labels == order[0] + 1)
    if grain[0].any() or grain[-1].any() or grain[:, 0].any() or grain[:, -1].any():
        raise ValueError(f"{path}: the grain touches the image border, so its outline would be cut; leave a "
                         "margin around it")
    contours = measure.find_contours(grain.astype(np.float64), 0.5)
    c = max(contours, key=lambda a: abs(signed_area(a)))
    c = measure.approximate_polygon(c, tolerance=0.5)
    xy = np.column_stack([c[:, 1], (grain.shape[0] - 1) - c[:, 0]])  # (row, col) -> (x, y up)
    return validate(xy, str(path))


def read_outline(path, threshold: float | None = None) -> np.ndarray:
    """A polygon CSV (``.csv``, ``.txt``) or an image (png, jpg, tif, bmp), by the file's suffix."""
    suffix = Path(path).suffix.lower()
    if suffix in (".csv", ".txt"):
        return read_polygon_csv(path)
    if suffix in IMAGE_SUFFIXES:
        return outline_from_image(path, threshold)
    raise ValueError(f"{path}: unknown outline file type {suffix or '(none)'!r}; expected .csv (x, y polygon) or an "
                     f"image ({', '.join(IMAGE_SUFFIXES)})")


# ---------------------------------------------------------------------------------------------------
# the lift to 3D
# ---------------------------------------------------------------------------------------------------

def importance_order(ring) -> np.ndarray:
    """Visvalingam–Whyatt ranking of the vertices of a closed polygon [h, 2]: the vertex indices in the order
    they would be removed (smallest triangle with its two current neighbours first). The last k entries
    are the k vertices that best keep the shape, so every subset is nested in the larger ones. The
    ranking is affine invariant (all triangle areas scale alike), so a stretched outline keeps it."""
    p = np.asarray(ring, dtype=np.float64)
    h = p.shape[0]
    prev, nxt = np.roll(np.arange(h), 1), np.roll(np.arange(h), -1)

    def tri(i):
        a, b, c = p[prev[i]], p[i], p[nxt[i]]
        return 0.5 * abs((a[0] - b[0]) * (c[1] - b[1]) - (a[1] - b[1]) * (c[0] - b[0]))

    area = np.array([tri(i) for i in range(h)])
    alive = np.ones(h, bool)
    order = []
    for _ in range(h):
        i = int(np.argmin(np.where(alive, area, np.inf)))  # ties: the lowest index, deterministic
        order.append(i)
        alive[i] = False
        area[i] = np.inf
        a, b = prev[i], nxt[i]
        nxt[a], prev[b] = b, a
        for j in (a, b):
            if alive[j]:
                area[j] = tri(j)
    return np.array(order, dtype=np.int64)


def _levels(n_vertices: int, h: int, perimeter: float, half_meridian: float, levels: int | None):
    """(K, counts [K]): the number of z levels and the outline points on each, symmetric about the equator,
    each in [3, h], summing to n_vertices − 2 (the two poles) where that is possible, else as near as
    possible. Odd K (one level is the equator, so the outline appears at full size) is preferred; among
    equal choices, the K whose meridian spacing best matches the equator's spacing."""
    budget = n_vertices - 2
    ideal = math.sqrt(budget * half_meridian * math.pi / (2 * perimeter)) - 1  # (K+1)² ≈ budget·π·M/(2P)
    if levels is not None:
        choices = [levels]
    else:
        top = max(1, budget // 3)
        exact = [K for K in range(1, top + 1) if K * 3 <= budget <= K * h]
        pool = exact or list(range(1, top + 1))
        choices = []
        for parity in (1, 0):  # the nearest odd and even K to the balance
            choices += sorted((K for K in pool if K % 2 == parity), key=lambda K: (abs(K - ideal), K))[:8]
    best = None
    for K in choices:
        half = np.sin(np.pi * np.arange(1, (K + 1) // 2 + 1) / (K + 1))  # levels 1 … ceil(K/2)
        s = np.concatenate([half, half[::-1][K % 2:]])
        counts = _allocate(s, min(max(budget, 3 * K), h * K), h)
        m_eq = counts[(K - 1) // 2]
        cost = abs(math.log((perimeter / m_eq) / (half_meridian / (K + 1))))
        key = (abs(int(counts.sum()) - budget), K % 2 == 0, cost)
        if best is None or key < best[0]:
            best = (key, K, counts)
    return best[1], best[2]


def _allocate(s, budget, cap):
    """Integer counts ≈ λ s (symmetric, in [3, cap]) summing to ``budget``, or one short where the parity
    (even K) or the caps leave no exact choice."""
    K = s.size
    mid = K // 2 if K % 2 else None

    def counts(lam):
        return np.clip(np.rint(lam * s), 3, cap).astype(np.int64)

    lo, hi = 0.0, budget / s.min() + cap
    for _ in range(200):  # largest λ with sum ≤ budget (the sum is a non-decreasing step function of λ)
        lam = 0.5 * (lo + hi)
        if counts(lam).sum() <= budget:
            lo = lam
        else:
            hi = lam
    m = counts(lo)
    diff = budget - int(m.sum())
    deficit = lo * s - m
    for j in np.argsort(-deficit[:K // 2], kind="stable"):  # pairs first, the most under-served
        if diff < 2:
            break
        if m[j] < cap:
            m[j] += 1
            m[K - 1 - j] += 1
            diff -= 2
    if diff >= 1 and mid is not None and m[mid] < cap:
        m[mid] += 1
    return m


def _frame_and_ring(p):
    """The convex hull [h, 2] of a validated outline in the outline's principal frame."""
    c, R = principal_axes_2d(p)
    return hull_2d((p - c) @ R)


def _plan(ring, ratio, n_vertices, levels):
    """(K, counts, L2, a) for a ring in its principal frame: see :func:`lift`."""
    h = ring.shape[0]
    L2 = float(np.ptp(ring, axis=0).min())
    a = 0.5 * ratio * L2
    perimeter = float(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1).sum())
    b = perimeter / (2 * math.pi)  # radius of the circle of the same perimeter
    half_meridian = math.pi * (3 * (a + b) - math.sqrt((3 * a + b) * (a + 3 * b))) / 2  # Ramanujan, half
    if n_vertices < 5:
        return 1, np.array([3]), L2, a
    K, counts = _levels(n_vertices, h, perimeter, half_meridian, levels)
    return K, counts, L2, a


def lift_levels(polygon, l3_over_l2: float = 0.75, n_vertices: int = 128) -> int:
    """The number of z levels K that :func:`lift` chooses for this outline and budget (pass it back as
    ``levels=`` to keep the sampling fixed while the outline is stretched)."""
    p = validate(polygon, "outline")
    return _plan(_frame_and_ring(p), float(l3_over_l2), int(n_vertices), None)[0]


def _level_points(ring, rank, K: int, counts, a: float, n_vertices: int) -> np.ndarray:
    """The points of :func:`lift` before the perturbation: K levels of nested outline subsets (``rank``,
    most significant last) at heights ±``a`` cos φ_k, scaled by sin φ_k, and the two poles."""
    h = ring.shape[0]
    if n_vertices < 5:  # a tetrahedron: a triangle and one pole
        idx = np.sort(rank[-3:])
        return np.vstack([np.column_stack([ring[idx], np.zeros(3)]), [[0.0, 0.0, a]]])
    phi = np.pi * np.arange(1, K + 1) / (K + 1)
    half = np.sin(phi[: (K + 1) // 2])
    sines = np.concatenate([half, half[::-1][K % 2:]])  # exactly symmetric
    zs = a * np.cos(phi)
    zs[K - 1 - np.arange(K // 2)] = -zs[: K // 2]
    if K % 2:
        zs[K // 2] = 0.0
    parts = [[[0.0, 0.0, a]]]
    for sk, zk, nk in zip(sines, zs, counts):
        idx = np.sort(rank[h - nk:])
        parts.append(np.column_stack([sk * ring[idx], np.full(nk, zk)]))
    parts.append([[0.0, 0.0, -a]])
    return np.vstack(parts)


def lift(polygon, l3_over_l2: float = 0.75, n_vertices: int = 128, seed: int = 0, *,
         levels: int | None = None) -> np.ndarray:
    """Points [m, 3] whose convex hull is a 3D grain core made from a 2D outline (Section 2.3).

    Construction:

    1. The outline is put in its principal frame (area centroid at the origin, elongation axis on x, so the
       outline's L1 lies along x and L2 along y) and replaced by its convex hull (the polyhedra are convex;
       callers decide whether a concave outline is acceptable, see :func:`concavity_depth`).
    2. The body's cross-section at height z is the outline shrunk about its centroid by the ellipsoidal
       profile s(z) = sqrt(1 − (2z/L3)²), for z in [−L3/2, L3/2]: a convex body (s is concave), of thickness
       L3 = ``l3_over_l2`` · L2 (the paper's L3 = 0.75 L2), sharp where the outline is.
    3. It is sampled on K levels z_k = (L3/2) cos φ_k, φ_k = π k/(K+1), k = 1 … K (K odd where possible, so
       the equator z = 0 is one), plus the two poles (0, 0, ±L3/2). Level k carries n_k ≈ λ sin φ_k hull
       points of the outline, the n_k most significant ones by Visvalingam–Whyatt ranking (nested subsets,
       so corners survive to the smallest levels), scaled by s(z_k) = sin φ_k. K is chosen so the spacing along the meridians
       matches the spacing along the equator, and Σ n_k + 2 = ``n_vertices``. Every such point is a vertex
       of the hull (s is strictly concave and the outline points are in convex position), so the hull has
       ``n_vertices`` vertices and 2·n_vertices − 4 triangles. (An outline with few corners cannot always
       be split exactly, e.g. a square has 4 points a level: then the nearest count, or an even K without
       an equator level; the count is checked to be within 10 % of the budget.) ``levels`` forces K.
    4. ``seed`` draws a tiny perturbation (10⁻⁶ L2) of every point, which breaks the exact coplanarity of the
       trapezoids between levels so the hull's triangulation does not depend on round-off.
    5. The points are turned about z into the principal axes of the hull's volume (the decimated levels
       shift them slightly from the outline's) and z is rescaled so that, measured along those axes,
       L3 = ``l3_over_l2`` · L2 exactly for the core.

    The result is centred on the hull's centroid, x along the long axis. Raises ValueError for a bad outline,
    ``l3_over_l2`` outside (0, 1] or ``n_vertices`` < 4.
    """
    from grainlab.shapes.polyhedron import mass_properties
    from grainlab.shapes.table import hull

    p = validate(polygon, "outline")
    ratio = float(l3_over_l2)
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"l3_over_l2 = {l3_over_l2!r}: must be in (0, 1] (L3 ≤ L2)")
    if isinstance(n_vertices, bool) or int(n_vertices) != n_vertices or n_vertices < 4:
        raise ValueError(f"n_vertices = {n_vertices!r}: must be an integer >= 4")
    n_vertices = int(n_vertices)
    if levels is not None and (int(levels) != levels or levels < 1):
        raise ValueError(f"levels = {levels!r}: must be an integer >= 1")

    ring = _frame_and_ring(p)
    h = ring.shape[0]
    K, counts, L2, a = _plan(ring, ratio, n_vertices, levels)
    rank = importance_order(ring)

    pts = _level_points(ring, rank, K, counts, a, n_vertices)

    rng = np.random.default_rng(seed)
    pts = pts + rng.normal(scale=1e-6 * L2, size=pts.shape)

    v, t = hull(pts)
    if abs(v.shape[0] - n_vertices) > 0.1 * n_vertices:
        raise ValueError(f"n_vertices = {n_vertices}: an outline with {h} hull corners lifts to {v.shape[0]} vertices "
                         "for that budget (more than 10 % off); ask for another count")
    mp = mass_properties(v, t, 0.0)
    pts = pts - mp["centroid"]
    C = np.trace(mp["inertia"]) / 2 * np.eye(3) - mp["inertia"]  # ∫ x xᵀ dV about the centroid
    _, E = np.linalg.eigh(C[:2, :2])
    e1 = E[:, 1] if E[0, 1] >= 0 else -E[:, 1]  # the elongation axis, turned as little as possible from x
    Rz = np.column_stack([e1, [-e1[1], e1[0]]])
    pts[:, :2] = pts[:, :2] @ Rz
    wx, wy = np.ptp(pts[:, :2], axis=0)
    pts[:, 2] *= ratio * min(wx, wy) / np.ptp(pts[:, 2])
    return pts
