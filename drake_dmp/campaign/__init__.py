"""Campaigns: thousands of seeded randomised trials of a skill, on a process pool or Dask.

``drake-dmp sweep CONFIG.yaml`` (:mod:`~drake_dmp.campaign.command`) reads a config
(:mod:`~drake_dmp.campaign.config`), runs its trials (:mod:`~drake_dmp.campaign.engine`:
``obstacle_2d`` in :mod:`~drake_dmp.campaign.obstacle_trials`, ``grasp`` in
:mod:`~drake_dmp.campaign.grasp_trials`) into a Parquet table of one row per trial, and
writes a summary and a plot (:mod:`~drake_dmp.campaign.summary`). Example configs are in
``drake_dmp/campaign/configs/`` (:func:`example_config`).

Layer: above the diagrams, beside the commands (no import from ``drake_dmp.commands``).
"""

from __future__ import annotations

from pathlib import Path

from drake_dmp.campaign.config import CampaignConfig, config_from_dict, load_config, trial_seed

CONFIGS = Path(__file__).parent / "configs"

__all__ = [
    "CONFIGS",
    "CampaignConfig",
    "config_from_dict",
    "example_config",
    "load_config",
    "trial_seed",
]


def example_config(name: str) -> Path:
    """Path of a packaged example config (``smoke``, ``obstacle_2d_10k``, ...)."""
    path = CONFIGS / f"{name}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
        raise ValueError(f"example config must be one of {known}; got {name!r}")
    return path
