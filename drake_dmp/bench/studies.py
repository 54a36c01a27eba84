"""The robustness studies of ``drake-dmp bench learning``: ``--noise`` and ``--padding``."""

from __future__ import annotations

import argparse
import json

import numpy as np

from drake_dmp.bench.machine import machine_info


def noise_levels(text: str) -> list[float]:
    """The ``--noise`` option's type: comma-separated fractions of the range in [0, 1)."""
    try:
        levels = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated fractions such as 0,0.01,0.05; got {text!r}"
        ) from None
    if not levels or not all(np.isfinite(x) and 0 <= x < 1 for x in levels):
        raise argparse.ArgumentTypeError(f"noise levels must be fractions in [0, 1); got {text!r}")
    return levels


def run_noise(args: argparse.Namespace, n_basis: int | None) -> int:
    """``--noise``: the reproduction error per noise level (N = ``n_basis`` or the first)."""
    from drake_dmp.bench.noise import format_noise_table, noise_json, run_noise_study

    study = run_noise_study(args.shapes, args.noise, n_basis=n_basis or args.n_basis[0])
    print(format_noise_table(study))
    return _write(args, "noise", noise_json(study))


def run_padding(args: argparse.Namespace) -> int:
    """``--padding``: detected duration changes under rest padding, clean and noisy."""
    from drake_dmp.bench.padding import format_padding_table, padding_json, run_padding_study

    study = run_padding_study(args.shapes, args.noise or (0.01, 0.05))
    print(format_padding_table(study))
    return _write(args, "padding", padding_json(study))


def _write(args: argparse.Namespace, key: str, study: dict) -> int:
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"machine": machine_info(), key: study}, indent=1))
        print(f"wrote {args.json}")
    return 0
