"""Converting the gymnasium-robotics models for Drake: STL to OBJ, and the model cache.

Drake's MuJoCo parser reads only OBJ meshes (:func:`read_stl`, :func:`write_obj`); converted
models live in a cache directory built once and atomically (:func:`build_into`).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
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


# -- converted models in the cache ---------------------------------------------------------------
@dataclass(frozen=True)
class ConvertedModel:
    """A converted, Drake-loadable model package in the cache.

    Attributes:
        directory: Cache directory holding ``package.xml``, the MJCF, ``meshes/``, licence.
        mjcf: The MJCF file.
        package_xml: ``package.xml`` of the cached package.
        package_name: The package's name (for ``package://`` URLs).
    """

    directory: Path
    mjcf: Path
    package_xml: Path
    package_name: str

    @staticmethod
    def at(directory: Path, model_name: str, package_name: str) -> ConvertedModel:
        """The model ``<directory>/<model_name>.xml`` with ``<directory>/package.xml``."""
        return ConvertedModel(
            directory, directory / f"{model_name}.xml", directory / "package.xml", package_name
        )

    @property
    def url(self) -> str:
        """``package://`` URL of the MJCF (once ``package_xml`` is in the parser's map)."""
        return f"package://{self.package_name}/{self.mjcf.name}"


def gymnasium_assets() -> tuple[str, Path]:
    """``(version, assets directory)`` of the installed gymnasium-robotics wheel.

    Found with ``importlib`` without importing the package (that would import gymnasium and
    mujoco).

    Raises:
        FileNotFoundError: If the package is not installed.
    """
    spec = importlib.util.find_spec("gymnasium_robotics")  # finds, does not import
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(
            "package 'gymnasium_robotics' not found; install gymnasium-robotics>=1.2"
        )
    root = Path(next(iter(spec.submodule_search_locations)))
    return importlib.metadata.version("gymnasium-robotics"), root / "envs" / "assets"


def cache_root() -> Path:
    """``$DRAKE_DMP_CACHE`` or ``~/.cache/drake_dmp``."""
    env = os.environ.get("DRAKE_DMP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "drake_dmp"


def cached_model(
    kind: str,
    key_text: str,
    model_name: str,
    package_name: str,
    build: Callable[[Path], None],
    *,
    cache_dir: str | os.PathLike | None = None,
) -> ConvertedModel:
    """The model ``<cache>/<kind>/<hash of key_text>/<model_name>.xml``, built on first use.

    Args:
        kind: Sub-directory of the cache root (``"panda"``, ``"shadow_hand"``).
        key_text: What the converted files depend on (versions, placements).
        model_name: MJCF file stem.
        package_name: Name in ``package.xml``.
        build: Writes the whole package into the directory it is given.
        cache_dir: Overrides the cache root (:func:`cache_root`).
    """
    key = hashlib.sha256(key_text.encode()).hexdigest()[:16]
    root = Path(cache_dir) if cache_dir is not None else cache_root()
    model = ConvertedModel.at(root / kind / key, model_name, package_name)
    build_into(model.directory, model.mjcf, build)
    return model


def build_into(directory: Path, marker: Path, build: Callable[[Path], None]) -> None:
    """Run ``build(tmp)`` in a temporary directory and rename it to ``directory``.

    Safe against concurrent processes: the loser of the rename race keeps the winner's copy
    (if its ``marker`` file exists). Nothing is done when ``marker`` exists already.
    """
    if marker.exists():
        return
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=directory.parent))
    try:
        build(tmp)
        tmp.chmod(0o755)
        try:
            tmp.rename(directory)
        except OSError:  # another process won the race
            if not marker.exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_package_xml(path: Path, name: str, version: str, description: str) -> None:
    """Write the ``package.xml`` of a converted (Apache-2.0) model package."""
    path.write_text(
        '<?xml version="1.0"?>\n<package format="2">\n'
        f"  <name>{name}</name>\n  <version>{version}</version>\n"
        f"  <description>{description}</description>\n"
        '  <maintainer email="none@example.com">drake_dmp</maintainer>\n'
        "  <license>Apache-2.0 (see LICENSE.md)</license>\n</package>\n"
    )
