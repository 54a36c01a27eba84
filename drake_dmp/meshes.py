"""Mesh conversion for Drake's MuJoCo parser, which reads only OBJ meshes: STL in, OBJ out."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def read_stl(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Reads a binary or ASCII STL file.

    Args:
        path: The STL file.

    Returns:
        ``(vertices, faces)``: unique vertices, shape (V, 3), and triangles as vertex indices,
        shape (F, 3), in the file's units.

    Raises:
        ValueError: If the file is neither valid binary nor ASCII STL.
    """
    data = Path(path).read_bytes()
    n = int(np.frombuffer(data[80:84], "<u4")[0]) if len(data) >= 84 else -1
    if n >= 0 and len(data) == 84 + 50 * n:
        record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
        corners = np.frombuffer(data, record, count=n, offset=84)["v"].reshape(-1, 3)
    elif data.lstrip()[:5].lower() == b"solid":
        words = data.decode("ascii", errors="replace").split()
        idx = [i for i, w in enumerate(words) if w == "vertex"]
        corners = np.array([[float(w) for w in words[i + 1 : i + 4]] for i in idx])
        if len(corners) == 0 or len(corners) % 3:
            raise ValueError(f"{path}: ASCII STL with {len(corners)} vertices (not 3 per facet)")
    else:
        raise ValueError(f"{path}: not a binary STL of {n} facets nor an ASCII STL")
    vertices, inverse = np.unique(corners.astype(np.float64), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3)


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Writes a triangle mesh as Wavefront OBJ with per-face normals.

    Args:
        path: Output file.
        vertices: Shape (V, 3).
        faces: Shape (F, 3), 0-based vertex indices, counter-clockwise seen from outside.
    """
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.where(length > 0, length, 1), [0.0, 0.0, 1.0])
    f = faces + 1
    n = np.arange(1, len(faces) + 1)
    lines = [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in vertices]
    lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in normals]
    lines += [f"f {a}//{k} {b}//{k} {c}//{k}" for (a, b, c), k in zip(f, n, strict=True)]
    Path(path).write_text("\n".join(lines) + "\n")
