"""Learning the grasp primitives: 20 DoF x 9 grasps (180 fit problems) in one call, cached.

:func:`learn_grasps` generates the demonstrations of :mod:`drake_dmp.hand.demonstrations` (D = 4 per
DoF and grasp), learns one :class:`~drake_dmp.model.primitives.PrimitiveSet` per grasp with
:func:`drake_dmp.learning.learn.learn` (paper Sec. 4 and 6.1, N = 5 by default) behind a single
progress bar over all problems, and caches the result on disk.

Cache: ``$DRAKE_DMP_CACHE/grasp_primitives/<key>/`` (default ``~/.cache/drake_dmp``), one
``<grasp>.npz`` per grasp (:meth:`PrimitiveSet.save` format) plus ``info.json``. The key is a
SHA-256 over the preprocessed demonstration arrays (so any change of the grasp data, the
glove model or the preprocessing changes it), the learning options, the
:class:`~drake_dmp.model.config.DmpConfig` and a format version. A cache directory is written
into a temporary directory and renamed into place, so concurrent runs are safe.

Run ``python -m drake_dmp.hand.primitives [--no-cache]`` to learn everything and print the
timing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
import time
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_dmp.demonstrations.recordings import ProcessedDemonstrations
from drake_dmp.hand.demonstrations import GloveConfig, all_grasp_demonstrations
from drake_dmp.hand.grasps import GraspLibrary, load_grasps
from drake_dmp.learning.learn import learn
from drake_dmp.model.config import DmpConfig
from drake_dmp.model.primitives import PrimitiveSet

__all__ = ["GraspPrimitives", "cache_root", "learn_grasps"]

_log = logging.getLogger(__name__)
_CACHE_VERSION = "1"


@dataclass(frozen=True)
class GraspPrimitives:
    """Learned primitives of several grasps.

    Attributes:
        primitives: {grasp key: primitives of the 20 controlled DoF, D = 4}.
        demonstrations: {grasp key: the preprocessed demonstrations they were learned from}.
        learn_seconds: Wall time of the learning itself (0 when loaded from the cache).
        n_problems: Number of per-DoF fit problems (20 per grasp).
        from_cache: Whether the primitives were read from the cache.
        cache_dir: The cache directory used, or None without caching.
        key: Cache key (hex).
    """

    primitives: Mapping[str, PrimitiveSet]
    demonstrations: Mapping[str, ProcessedDemonstrations]
    learn_seconds: float
    n_problems: int
    from_cache: bool
    cache_dir: Path | None
    key: str

    def __getitem__(self, grasp: str) -> PrimitiveSet:
        """Primitives of ``grasp`` (key)."""
        if grasp not in self.primitives:
            raise KeyError(f"grasp {grasp!r} was not learned; learned: {sorted(self.primitives)}")
        return self.primitives[grasp]


def cache_root() -> Path:
    """``$DRAKE_DMP_CACHE`` or ``~/.cache/drake_dmp``."""
    env = os.environ.get("DRAKE_DMP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "drake_dmp"


def _key(demos: Mapping[str, ProcessedDemonstrations], options: dict) -> str:
    h = hashlib.sha256()
    h.update(json.dumps({"version": _CACHE_VERSION, **options}, sort_keys=True).encode())
    for name, p in demos.items():
        h.update(name.encode())
        h.update(json.dumps(list(p.dof_names)).encode())
        for array in (p.positions, p.velocities, p.accelerations, p.durations, p.goals):
            h.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return h.hexdigest()[:20]


def _load(directory: Path, keys: Iterable[str]) -> dict[str, PrimitiveSet] | None:
    try:
        return {k: PrimitiveSet.load(directory / f"{k}.npz") for k in keys}
    except (OSError, ValueError) as err:
        _log.warning("ignoring unreadable grasp primitive cache %s (%s)", directory, err)
        return None


def _store(directory: Path, primitives: Mapping[str, PrimitiveSet], info: dict) -> None:
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=directory.parent))
    try:
        for k, prims in primitives.items():
            prims.save(tmp / f"{k}.npz")
        (tmp / "info.json").write_text(json.dumps(info, indent=2))
        tmp.chmod(0o755)
        try:
            tmp.rename(directory)
        except OSError:  # another process won the race; keep its copy
            if not directory.exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def learn_grasps(
    grasps: Iterable[str] | None = None,
    *,
    n_basis: int = 5,
    optimize_basis: bool = True,
    refine: bool = False,
    dmp_config: DmpConfig | None = None,
    glove: GloveConfig | None = None,
    library: GraspLibrary | None = None,
    seed: int = 0,
    cache: bool = True,
    cache_dir: str | os.PathLike | None = None,
    progress: bool | None = None,
) -> GraspPrimitives:
    """Learn (or load) the primitives of several grasps, 20 DoF each.

    Args:
        grasps: Grasp keys or names; default all nine.
        n_basis: Number N of basis functions per DoF (paper: 5).
        optimize_basis: Learn centres and widths (NLP (6)); False: fixed basis.
        refine: Also minimise the reproduced position error (slower, beyond the paper).
        dmp_config: Fixed parameters (default: Table 1).
        glove: Demonstration generator settings (default :class:`GloveConfig`).
        library: Grasp library (default: the packaged one).
        seed: Seed of the demonstration generator.
        cache: Read and write the on-disk cache.
        cache_dir: Cache root instead of :func:`cache_root`.
        progress: Show a progress bar over the fit problems; None: on a terminal.

    Returns:
        The primitives, the demonstrations and the timing.
    """
    library = load_grasps() if library is None else library
    dmp_config = DmpConfig() if dmp_config is None else dmp_config
    glove = GloveConfig() if glove is None else glove
    demos = all_grasp_demonstrations(grasps, library=library, config=glove, seed=seed)
    options = {
        "n_basis": int(n_basis),
        "optimize_basis": bool(optimize_basis),
        "refine": bool(refine),
        "dmp_config": dmp_config.to_dict(),
    }
    key = _key(demos, options)
    directory = (Path(cache_dir) if cache_dir is not None else cache_root()) / "grasp_primitives"
    directory = directory / key
    frozen_demos = types.MappingProxyType(demos)
    if cache and directory.exists():
        loaded = _load(directory, demos)
        if loaded is not None:
            _log.info("loaded %d grasp primitive sets from %s", len(loaded), directory)
            return GraspPrimitives(
                types.MappingProxyType(loaded),
                frozen_demos,
                0.0,
                sum(p.n_dofs for p in demos.values()),
                True,
                directory,
                key,
            )
    n_problems = sum(p.n_dofs for p in demos.values())
    show = progress if progress is not None else sys.stderr.isatty()
    learned = {}
    start = time.perf_counter()
    with tqdm(total=n_problems, desc="learning grasp DMPs", unit="DoF", disable=not show) as bar:
        for name, processed in demos.items():
            bar.set_postfix_str(name)
            learned[name] = learn(
                processed,
                n_basis,
                optimize_basis=optimize_basis,
                refine=refine,
                config=dmp_config,
                progress=False,
            )
            bar.update(processed.n_dofs)
    seconds = time.perf_counter() - start
    _log.info("learned %d problems in %.2f s", n_problems, seconds)
    if cache:
        info = {"key": key, "options": options, "seconds": seconds, "grasps": list(learned)}
        _store(directory, learned, info)
    return GraspPrimitives(
        types.MappingProxyType(learned),
        frozen_demos,
        seconds,
        n_problems,
        False,
        directory if cache else None,
        key,
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m drake_dmp.hand.primitives``: learn all grasps and print the timing."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-cache", action="store_true", help="learn even if cached")
    parser.add_argument("--n-basis", type=int, default=5)
    args = parser.parse_args(argv)
    result = learn_grasps(n_basis=args.n_basis, cache=not args.no_cache, progress=True)
    source = f"cache {result.cache_dir}" if result.from_cache else "learned"
    print(
        f"{len(result.primitives)} grasps, {result.n_problems} DoF problems, N = {args.n_basis}: "
        f"{result.learn_seconds:.2f} s ({source})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
