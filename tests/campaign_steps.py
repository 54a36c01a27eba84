"""Recorded steps of the 2-D campaign: the MPC of a trial rebuilt from its seed, and a step.

A recorded step is the state x (absolute) and the step's rows (normals, absolute offsets,
active mask; ``MpcStep.constraint_*``) under the keys ``{trial}_{k}_{x|Hc|Ec|act}`` of an
``.npz`` file in tests/data. The MPC comes from the scenario only (no simulation).
"""

from drake_dmp.campaign import example_config, load_config
from drake_dmp.campaign.engine import trial_seed
from drake_dmp.diagrams.obstacle_2d import build_mpc_diagram
from drake_dmp.online.mpc.scenarios import sample_scenario


def recorded_step(data, trial, k):
    """``(mpc, x, Hc, Ec, act)`` of the recorded step k of ``obstacle_2d_10k`` trial ``trial``."""
    config = load_config(example_config("obstacle_2d_10k"))
    scenario = sample_scenario(config.params, trial_seed(config.seed, trial))
    mpc = build_mpc_diagram(
        scenario.primitives, horizon=scenario.horizon, obstacles=scenario.polytopes(),
        duration=scenario.duration,
    ).mpc  # fmt: skip
    x, Hc, Ec, act = (data[f"{trial}_{k}_{n}"] for n in ("x", "Hc", "Ec", "act"))
    return mpc, x, Hc, Ec, act
