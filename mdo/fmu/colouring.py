"""Column colouring of the FMU's Jacobian: which inputs can share one seed.

Two inputs (columns) that no output (row) depends on jointly can be perturbed, or seeded, in one
call; one colouring rule serves the node-stacked Jacobian (array FMUs, finite differences) and
the inputs of one node (scalar FMUs looped node by node).
"""
from __future__ import annotations

import collections

import numpy as np


def greedy_colouring(columns) -> tuple[dict, int]:
    """columns: (column, rows) in the order to colour. First fit: a column takes the first colour
    none of whose rows it shares. Returns ({column: colour}, number of colours)."""
    colours, used = {}, []
    for col, rows in columns:
        for ci, occupied in enumerate(used):
            if occupied.isdisjoint(rows):
                occupied.update(rows)
                colours[col] = ci
                break
        else:
            used.append(set(rows))
            colours[col] = len(used) - 1
    return colours, len(used)


def plan_global(pairs, nn: int, n_in: int, n_out: int):
    """Seeds over the node-stacked Jacobian (global column c * nn + node) for `pairs`
    [(of, wrt, k_out, c_in, rows, cols)]. Returns (seeds (n_colours, n_in nn), sens buffer
    (n_colours, n_out nn), scatter [(colour, global row, global column) per pair entry], scatter_flat
    [indices into the flattened sensitivities per pair])."""
    col_rows = collections.defaultdict(list)  # global column -> global rows
    entries = []  # (pair index, entry index, global row, global column)
    for p, (of, wrt, k, c, rows, cols) in enumerate(pairs):
        for e, (r, cc) in enumerate(zip(rows.tolist(), cols.tolist())):
            g_r, g_c = k * nn + r, c * nn + cc
            col_rows[g_c].append(g_r)
            entries.append((p, e, g_r, g_c))
    colours, n_colours = greedy_colouring((g_c, col_rows[g_c]) for g_c in sorted(col_rows))
    seeds = np.zeros((n_colours, n_in * nn))
    for g_c, ci in colours.items():
        seeds[ci, g_c] = 1.0
    sens = np.zeros((n_colours, n_out * nn))
    # Per pair, in entry order: (colour, global row, global column), so scattering is vectorised.
    per_pair = collections.defaultdict(list)
    for p, e, g_r, g_c in entries:
        per_pair[p].append((e, colours[g_c], g_r, g_c))
    scatter = []
    for p in range(len(pairs)):
        items = sorted(per_pair[p])
        scatter.append(tuple(np.array([t[i] for t in items], dtype=np.int64) for i in (1, 2, 3)))
    # The same (colour, row) pairs as indices into the flattened sensitivities: one 1-D take per pair.
    scatter_flat = [ci * sens.shape[1] + gr for ci, gr, _ in scatter]
    return seeds, sens, scatter, scatter_flat


def plan_per_node(pattern, nn: int, n_in: int, n_out: int):
    """Seed groups over the inputs of one node: [(seed (n_in,), sens buffer (nn, n_out), columns)]."""
    touches = [{k for (k, c) in pattern if c == ci} for ci in range(n_in)]
    colours, n_colours = greedy_colouring((ci, touches[ci]) for ci in range(n_in) if touches[ci])
    groups = []
    for g in range(n_colours):
        cols = [ci for ci in sorted(colours) if colours[ci] == g]
        seed = np.zeros(n_in)
        seed[cols] = 1.0
        groups.append((seed, np.zeros((nn, n_out)), set(cols)))
    return groups
