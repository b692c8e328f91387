#!/usr/bin/env python3
"""Read .vtu files with meshio (a real VTK XML reader) and print every array, for the Rust test
tests/mpi_runs.rs (the pieces of a distributed run's snapshots against one process's files).

    python3 tests/tools/vtu_arrays.py FILE [FILE ...]

Exit 3 (with a message on stderr) when meshio or numpy cannot be imported. The JSON:
{"FILE": {"points": [[bits, bits, bits], ...], "cells": [[point ids], ...],
"point_data": {name: [row, ...]}, "cell_data": {name: [row, ...]}}}, where a floating-point value
is its bit pattern (an unsigned integer: the file's single precision as uint32, double as uint64)
so that equal values compare equal bit for bit, an integer is itself, and a row of one component
is a number, of several a list.
"""
import json
import sys

try:
    import meshio
    import numpy as np
except ImportError as e:  # pragma: no cover - the Rust test reports it
    print(f"meshio/numpy not importable: {e}", file=sys.stderr)
    sys.exit(3)


def rows(a):
    a = np.asarray(a)
    if a.dtype == np.float32:
        a = a.view(np.uint32)
    elif a.dtype == np.float64:
        a = a.view(np.uint64)
    if a.ndim > 1 and a.shape[1] == 1:
        a = a[:, 0]
    return a.tolist()


def arrays(path):
    m = meshio.read(path, file_format="vtu")
    cells = []
    for c in m.cells:
        cells.extend(np.asarray(c.data).tolist())
    return {
        "points": rows(m.points),
        "cells": cells,
        "point_data": {n: rows(a) for n, a in m.point_data.items()},
        "cell_data": {
            n: rows(np.concatenate([np.asarray(b) for b in blocks]))
            for n, blocks in m.cell_data.items()
        },
    }


if __name__ == "__main__":
    json.dump({p: arrays(p) for p in sys.argv[1:]}, sys.stdout)
