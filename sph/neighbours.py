"""Neighbour search: a cell-linked list in numba, O(N), rebuilt every step or, with a Verlet
skin (sph.stages.VerletSkin), when the skin is used up.

Cells have half the side of the largest support radius, so the neighbours of a particle lie
in the 5^d cells around its own (SPAN = 2 cells either way). The result is a CSR list
(`nbr_start`, `nbr_index`) of the pairs within the pair support radius
kappa * (h_i + h_j) / 2, i != j, for the first `n_rows` particles (the real ones); the
columns may be any of the `n` points (real and ghost). Neighbours of a row come out in cell
order, which keeps memory access local; order_rows_upper_first then puts a row's columns
j > i first, for the pair sweeps.
"""
import numpy as np
from numba import njit, prange

#: Cells have the side reach / SPAN and a search visits SPAN cells either way: with 2, the
#: candidates fill (5/2)^3 reach^3 instead of 3^3 reach^3, 42% fewer distance checks in 3-D
#: (a 97k-particle block: 140 -> 75 ms per build on 2 threads; SPAN = 3 measured the same)
SPAN = 2


@njit(cache=True)
def _cell_coordinates(x, origin, cell_size, ncell):
    n, dim = x.shape
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        for d in range(dim - 1, -1, -1):
            k = int((x[i, d] - origin[d]) / cell_size)
            k = min(max(k, 0), ncell[d] - 1)
            c = c * ncell[d] + k
        cell[i] = c
    return cell


@njit(cache=True)
def build_cell_list(x, cell_size):
    """Sort points into cells of side cell_size [m].

    Returns (origin (dim,), ncell (dim,) int, cell_start (ncells+1,), cell_points (n,)),
    the points of cell c being cell_points[cell_start[c]:cell_start[c+1]].
    """
    n, dim = x.shape
    origin = np.empty(dim)
    ncell = np.empty(dim, dtype=np.int64)
    for d in range(dim):
        lo = x[0, d]
        hi = x[0, d]
        for i in range(n):
            lo = min(lo, x[i, d])
            hi = max(hi, x[i, d])
        origin[d] = lo - 1e-9 * max(1.0, abs(lo))
        ncell[d] = max(1, int((hi - origin[d]) / cell_size) + 1)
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
    k0 = min(max(int((xi0 - origin[0]) / cell_size), 0), ncell[0] - 1)
    lo0, hi0 = max(k0 - SPAN, 0), min(k0 + SPAN, ncell[0] - 1)
    lo1 = hi1 = lo2 = hi2 = 0
    n1 = 1
    if dim > 1:
        n1 = ncell[1]
        k1 = min(max(int((xi1 - origin[1]) / cell_size), 0), ncell[1] - 1)
        lo1, hi1 = max(k1 - SPAN, 0), min(k1 + SPAN, ncell[1] - 1)
    if dim > 2:
        k2 = min(max(int((xi2 - origin[2]) / cell_size), 0), ncell[2] - 1)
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
