"""Neighbour search: a cell-linked list in numba, O(N), rebuilt every step or, with a Verlet
skin (sph.stages.VerletSkin), when the skin is used up.

Cells have half the side of the largest support radius, so the neighbours of a particle lie
in the 5^d cells around its own (SPAN = 2 cells either way). The result is a CSR list
(`nbr_start`, `nbr_index`) of the pairs within the pair support radius
kappa * (h_i + h_j) / 2, i != j, for the first `n_rows` particles (the real ones); the
columns may be any of the `n` points (real and ghost). Neighbours of a row come out in cell
order, which keeps memory access local; order_rows_upper_first then puts a row's columns
j > i first, for the pair sweeps.

The grid spans the points' bounding box unless that would take more than MAX_CELLS_PER_POINT
cells per point: a particle thrown far from the others would stretch it over the empty space
between, its memory growing as the distance to the power dim (one particle 100 m off the
diagonal of a 3-m block at 0.2 m took 1.3 GB and 2.9 s; 1 km, a MemoryError). The grid then
spans the bulk of the points (module function _bulk_window) and the points outside it are
counted in its border cells. The search stays exact: clamping a coordinate to the grid is a
contraction, so two points within reach are at most SPAN cells apart after it as before.
"""
import numpy as np
from numba import njit, prange

#: Cells have the side reach / SPAN and a search visits SPAN cells either way: with 2, the
#: candidates fill (5/2)^3 reach^3 instead of 3^3 reach^3, 42% fewer distance checks in 3-D
#: (a 97k-particle block: 140 -> 75 ms per build on 2 threads; SPAN = 3 measured the same)
SPAN = 2


#: The most cells the grid may have per point (and at least MIN_CELLS): 16 bytes a cell,
#: against some 500 bytes a point for its neighbour list. A block of particles fills about
#: one cell per point (cells of side h), so only a grid more than 98% empty reaches it.
MAX_CELLS_PER_POINT = 64
MIN_CELLS = 1 << 20


@njit(cache=True)
def _cell_index(xd, origin_d, cell_size, ncell_d):
    """The cell of coordinate xd along one axis, points outside the grid in its border
    cells (clamped as a float first: a far point's quotient may not fit an integer)."""
    q = (xd - origin_d) / cell_size
    return int(min(max(q, 0.0), ncell_d - 1.0))


@njit(cache=True)
def _cell_coordinates(x, origin, cell_size, ncell):
    n, dim = x.shape
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        for d in range(dim - 1, -1, -1):
            c = c * ncell[d] + _cell_index(x[i, d], origin[d], cell_size, ncell[d])
        cell[i] = c
    return cell


@njit(cache=True)
def _grid(lo, hi, cell_size, origin, ncell):
    """Fill origin and ncell for the box [lo, hi] (dim,) [m]; returns the number of cells
    (as a float, which cannot overflow)."""
    total = 1.0
    for d in range(lo.shape[0]):
        origin[d] = lo[d] - 1e-9 * max(1.0, abs(lo[d]))
        span = min((hi[d] - origin[d]) / cell_size, 1e15)
        ncell[d] = max(1, int(span) + 1)
        total *= ncell[d]
    return total


@njit(cache=True)
def _bulk_window(x, cell_size, cap, origin, ncell):
    """A grid of at most cap cells over the bulk of the points: along each axis the range
    left when the `trim` lowest and highest coordinates are set aside, trim = 1, 2, 4, ...
    until the grid fits (a few thrown particles: trim about their number), at most a
    quarter of the points; past that, the grid is cut to cap^(1/dim) cells a side about the
    middle of that range. Fills origin and ncell."""
    n, dim = x.shape
    coords = np.empty((dim, n))
    for d in range(dim):
        coords[d] = np.sort(x[:, d])
    lo = coords[:, 0].copy()
    hi = coords[:, n - 1].copy()
    trim = 1
    while trim <= n // 4:
        for d in range(dim):
            lo[d] = coords[d, trim]
            hi[d] = coords[d, n - 1 - trim]
        if _grid(lo, hi, cell_size, origin, ncell) <= cap:
            return
        trim *= 2
    _grid(lo, hi, cell_size, origin, ncell)
    side = max(1, int(cap ** (1.0 / dim)))
    for d in range(dim):
        if ncell[d] > side:
            origin[d] = 0.5 * (lo[d] + hi[d]) - 0.5 * side * cell_size
            ncell[d] = side


@njit(cache=True)
def build_cell_list(x, cell_size):
    """Sort points into cells of side cell_size [m]; the grid spans the points' bounding
    box, or, if that takes more than max(MIN_CELLS, MAX_CELLS_PER_POINT n) cells, the bulk
    of the points, those outside it being in its border cells (module docstring).

    Returns (origin (dim,), ncell (dim,) int, cell_start (ncells+1,), cell_points (n,)),
    the points of cell c being cell_points[cell_start[c]:cell_start[c+1]].
    """
    n, dim = x.shape
    origin = np.empty(dim)
    ncell = np.empty(dim, dtype=np.int64)
    lo = np.empty(dim)
    hi = np.empty(dim)
    for d in range(dim):
        lo[d] = x[0, d]
        hi[d] = x[0, d]
        for i in range(n):
            lo[d] = min(lo[d], x[i, d])
            hi[d] = max(hi[d], x[i, d])
    cap = max(MIN_CELLS, MAX_CELLS_PER_POINT * n)
    if _grid(lo, hi, cell_size, origin, ncell) > cap:
        _bulk_window(x, cell_size, cap, origin, ncell)
    total = 1
    for d in range(dim):
        total *= ncell[d]
    cell = _cell_coordinates(x, origin, cell_size, ncell)
    cell_start = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        cell_start[cell[i] + 1] += 1
    for c in range(total):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    cell_points = np.empty(n, dtype=np.int32)
    for i in range(n):
        cell_points[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return origin, ncell, cell_start, cell_points


@njit(cache=True)
def _visit_cells(i, x, h, support_ratio, origin, cell_size, ncell, cell_start, cell_points,
                 x_sorted, h_sorted, out_index, offset, limit):
    """Count the neighbours of i and write the first `limit` of them from out_index[offset]
    on (limit 0: count only); returns the count. The candidates are read from x_sorted,
    h_sorted (the points in cell order), so that a row of cells is one contiguous run of
    memory. Scalars only: a small array allocated per particle cost more than the search
    (measured 4 us against 1 us per particle in 3-D)."""
    dim = x.shape[1]
    xi0 = x[i, 0]
    xi1 = x[i, 1] if dim > 1 else 0.0
    xi2 = x[i, 2] if dim > 2 else 0.0
    k0 = _cell_index(xi0, origin[0], cell_size, ncell[0])
    lo0, hi0 = max(k0 - SPAN, 0), min(k0 + SPAN, ncell[0] - 1)
    lo1 = hi1 = lo2 = hi2 = 0
    n1 = 1
    if dim > 1:
        n1 = ncell[1]
        k1 = _cell_index(xi1, origin[1], cell_size, ncell[1])
        lo1, hi1 = max(k1 - SPAN, 0), min(k1 + SPAN, ncell[1] - 1)
    if dim > 2:
        k2 = _cell_index(xi2, origin[2], cell_size, ncell[2])
        lo2, hi2 = max(k2 - SPAN, 0), min(k2 + SPAN, ncell[2] - 1)
    half_reach = 0.5 * support_ratio
    hi_ = h[i]
    count = 0
    for c2 in range(lo2, hi2 + 1):
        for c1 in range(lo1, hi1 + 1):
            row = (c2 * n1 + c1) * ncell[0]
            # the cells c0 = lo0..hi0 of one row are contiguous in cell_points
            for k in range(cell_start[row + lo0], cell_start[row + hi0 + 1]):
                d = xi0 - x_sorted[k, 0]
                r2 = d * d
                if dim > 1:
                    d = xi1 - x_sorted[k, 1]
                    r2 += d * d
                if dim > 2:
                    d = xi2 - x_sorted[k, 2]
                    r2 += d * d
                reach = half_reach * (hi_ + h_sorted[k])
                if r2 < reach * reach:
                    j = cell_points[k]
                    if j != i:
                        if count < limit:
                            out_index[offset + count] = j
                        count += 1
    return count


#: Rows are searched in this many chunks, in parallel, each writing into its own region
NEIGHBOUR_CHUNKS = 64


@njit(cache=True, parallel=True)
def build_neighbour_list(x, h, n_rows, support_ratio):
    """CSR neighbour list of the first n_rows points among all points x (n, dim) [m].

    h (n,) smoothing lengths [m]; a pair (i, j) is listed when |x_i - x_j| <
    support_ratio (h_i + h_j)/2. Returns (nbr_start (n_rows+1,), nbr_index (pairs,)).

    One search per row: each chunk of rows writes into its own region of a work array sized
    from a sample of rows (1.3 times their mean count), and the regions are then packed. A
    chunk that outgrows its region (denser than the sample) is searched again, with its
    counts known, straight into the packed list.
    """
    n, dim = x.shape
    hmax = 0.0
    for i in range(h.shape[0]):
        hmax = max(hmax, h[i])
    cell_size = support_ratio * hmax / SPAN
    origin, ncell, cell_start, cell_points = build_cell_list(x, cell_size)
    x_sorted = np.empty((n, dim))
    h_sorted = np.empty(n)
    for k in prange(n):
        j = cell_points[k]
        h_sorted[k] = h[j]
        for d in range(dim):
            x_sorted[k, d] = x[j, d]
    dummy = np.empty(0, dtype=np.int32)
    # the region per row: from every 64th row's count
    sample = 0
    n_sample = 0
    for i in range(0, n_rows, 64):
        sample += _visit_cells(i, x, h, support_ratio, origin, cell_size, ncell, cell_start,
                               cell_points, x_sorted, h_sorted, dummy, 0, 0)
        n_sample += 1
    per_row = int(1.3 * sample / max(n_sample, 1)) + 8
    rows = (n_rows + NEIGHBOUR_CHUNKS - 1) // NEIGHBOUR_CHUNKS
    region = rows * per_row
    # int32 columns: half the memory of the list, which is most of the memory per particle
    work = np.empty(NEIGHBOUR_CHUNKS * region, dtype=np.int32)
    counts = np.zeros(n_rows + 1, dtype=np.int64)
    overflow = np.zeros(NEIGHBOUR_CHUNKS, dtype=np.bool_)
    for b in prange(NEIGHBOUR_CHUNKS):
        used = 0
        for i in range(b * rows, min((b + 1) * rows, n_rows)):
            room = 0 if overflow[b] else region - used
            count = _visit_cells(i, x, h, support_ratio, origin, cell_size, ncell, cell_start,
                                 cell_points, x_sorted, h_sorted, work, b * region + used, room)
            counts[i + 1] = count
            if count > room:
                overflow[b] = True
            used += count
    for i in range(n_rows):
        counts[i + 1] += counts[i]
    nbr_index = np.empty(counts[n_rows], dtype=np.int32)
    for b in prange(NEIGHBOUR_CHUNKS):
        lo = min(b * rows, n_rows)
        hi = min((b + 1) * rows, n_rows)
        if overflow[b]:
            for i in range(lo, hi):
                _visit_cells(i, x, h, support_ratio, origin, cell_size, ncell, cell_start,
                             cell_points, x_sorted, h_sorted, nbr_index, counts[i],
                             counts[i + 1] - counts[i])
        else:
            start = counts[lo]
            for k in range(counts[hi] - start):
                nbr_index[start + k] = work[b * region + k]
    return counts, nbr_index


@njit(cache=True, parallel=True)
def order_rows_upper_first(nbr_start, nbr_index, n_rows):
    """Reorder each row in place so that its columns j > i come first (each part keeps its
    cell order); returns upper (n_rows,) int32, the number of such columns per row.

    The pair sweeps evaluate a pair of real particles once, in the row of its lower index
    (sph/rates.py): they read nbr_index[nbr_start[i] : nbr_start[i] + upper[i]] and skip
    the rest (ghost columns, j >= n_rows > i, are all in the upper part)."""
    upper = np.zeros(n_rows, dtype=np.int32)
    chunk = (n_rows + NEIGHBOUR_CHUNKS - 1) // NEIGHBOUR_CHUNKS
    for b in prange(NEIGHBOUR_CHUNKS):
        lower = np.empty(64, dtype=np.int32)
        for i in range(b * chunk, min((b + 1) * chunk, n_rows)):
            lo = nbr_start[i]
            hi = nbr_start[i + 1]
            if hi - lo > lower.shape[0]:
                lower = np.empty(2 * (hi - lo), dtype=np.int32)
            n_up = 0
            n_low = 0
            for k in range(lo, hi):
                j = nbr_index[k]
                if j > i:
                    nbr_index[lo + n_up] = j
                    n_up += 1
                else:
                    lower[n_low] = j
                    n_low += 1
            for k in range(n_low):
                nbr_index[lo + n_up + k] = lower[k]
            upper[i] = n_up
    return upper


@njit(cache=True)
def build_neighbour_list_brute_force(x, h, n_rows, support_ratio):
    """O(N^2) oracle for build_neighbour_list (same pairs, same order within each row not
    guaranteed); for tests."""
    n, dim = x.shape
    counts = np.zeros(n_rows + 1, dtype=np.int64)
    out = []
    for i in range(n_rows):
        for j in range(n):
            if j == i:
                continue
            r2 = 0.0
            for d in range(dim):
                r2 += (x[i, d] - x[j, d]) ** 2
            reach = support_ratio * 0.5 * (h[i] + h[j])
            if r2 < reach * reach:
                out.append(j)
                counts[i + 1] += 1
    for i in range(n_rows):
        counts[i + 1] += counts[i]
    return counts, np.array(out, dtype=np.int32)
