# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · Learning generalized DMPs from demonstrations
#
# This tutorial follows Sec. 4 of Krug & Dimitrov (2015). A demonstration of one degree of
# freedom (DoF) is encoded by the transformation system (2),
# $\ddot q = \alpha/\tau^2\, q + \beta/\tau\, \dot q + u(s)/\tau^2$, driven by the phase
# $s = t/\tau$ (1) and the forcing term $u(s) = \sum_n \Psi_n(s)\, w_n$ (3) with Gaussian
# basis functions $\Psi_n = \exp(-\tfrac12 (s - c_n)^2/\sigma_n^2)$.
#
# The usual DMP fit fixes the centres $c_n$ and widths $\sigma_n$ and solves a linear least
# squares problem for the weights. The paper instead optimises the centres and widths too
# (NLP (6)) under the constraints (5), which keep every basis function below $\epsilon$ at
# $s = 1$ so that the system converges to its goal.
#
# We use the LASA handwriting data set (2-D, in mm) that ships with the package.

# %%
import os
import warnings

import matplotlib.pyplot as plt
import numpy as np

import drake_dmp
from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.recordings import DemonstrationWarning
from drake_dmp.model.basis import gaussian_basis

# Under test the notebook runs a shorter version of itself.
FAST = os.environ.get("DRAKE_DMP_TUTORIAL_FAST", "") not in ("", "0")
N_BASIS = 5
SHAPE = "Angle"
# LASA demonstrations end while still moving; preprocessing warns about it.
warnings.simplefilter("ignore", DemonstrationWarning)

# %% [markdown]
# ## One demonstration
#
# `preprocess` segments the motion, smooths and differentiates it, rescales time to
# $\bar t \in [0, 1]$, shifts it to end at the origin and resamples it to $M = 100$ points.

# %%
one = load_lasa(SHAPE)[0:1].preprocess(n_samples=100)
print(one.positions.shape, "(F, D, M)", "duration", one.durations, "s")

fixed = drake_dmp.learn(one, N_BASIS, optimize_basis=False)
optimised = drake_dmp.learn(one, N_BASIS)
for label, p in [("fixed", fixed), ("optimised", optimised)]:
    objectives = [f"{info['objective']:.3g}" for info in p.fit_info]
    print(f"{label:>10}: acceleration residual (6) per DoF {objectives}")

# %% [markdown]
# ## The basis functions (Fig. 2)
#
# The fixed basis is equidistant with widths on the constraint $\sigma_n = \hat\sigma(1 - c_n)$.
# The optimised basis moves the centres to where the forcing term needs them; the widths
# still shrink towards $s = 1$ because of (5).

# %%
s = np.linspace(0, 1.2, 600)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
for ax, (label, p) in zip(axes, [("fixed", fixed), ("optimised", optimised)], strict=True):
    ax.plot(s, gaussian_basis(s, p.centers[0], p.widths[0]))
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_title(f"{label} basis, DoF x (N = {N_BASIS})")
    ax.set_xlabel("phase s")
axes[0].set_ylabel(r"$\Psi_n(s)$")
fig.tight_layout()

# %% [markdown]
# ## The reproduction (Fig. 3)
#
# Each learned system is integrated from the demonstration's initial state and compared
# with the raw demonstration, in mm and seconds.

# %%
t = one.raw_times[0]
q = one.raw_positions[0]
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
for f, ax in enumerate(axes):
    ax.plot(t, q[:, f], color="C6", lw=3, alpha=0.6, label="demonstration")
    for label, p, style in [("fixed", fixed, "--"), ("optimised", optimised, "k--")]:
        r = p.reproduce(0, times=t)
        mse = np.mean((r.positions[:, f] - q[:, f]) ** 2)
        ax.plot(t, r.positions[:, f], style, label=f"{label} (MSE {mse:.3g} mm²)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{one.dof_names[f]} (mm)")
    ax.legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# ## Several demonstrations sharing one basis
#
# For D demonstrations of a DoF, the generalized DMP shares one set of basis functions and
# learns one weight vector per demonstration: $N (D + 2)$ parameters per DoF. These D systems
# are what the online controller later blends.

# %%
all_demos = load_lasa(SHAPE)
if FAST:
    all_demos = all_demos[0:3]
many = all_demos.preprocess(n_samples=100)
shared_fixed = drake_dmp.learn(many, N_BASIS, optimize_basis=False)
shared = drake_dmp.learn(many, N_BASIS)
print("centres per DoF:\n", shared.centers.round(3))
print("weights shape (F, D, N):", shared.weights.shape)


def position_mse(p, demos):
    """Mean position MSE of all reproductions against the raw demonstrations (mm²)."""
    errors = []
    for d, (t, q) in enumerate(zip(demos.raw_times, demos.raw_positions, strict=True)):
        errors.append(np.mean((p.reproduce(d, times=t).positions - q) ** 2))
    return float(np.mean(errors))


mse_fixed, mse_optimised = position_mse(shared_fixed, many), position_mse(shared, many)
print(f"position MSE fixed {mse_fixed:.3g} mm², optimised {mse_optimised:.3g} mm²")
assert mse_optimised < mse_fixed  # the optimised basis reproduces the demonstrations better

# %%
fig, ax = plt.subplots(figsize=(5, 4.5))
for d, (t, q) in enumerate(zip(many.raw_times, many.raw_positions, strict=True)):
    r = shared.reproduce(d, times=t).positions
    ax.plot(q[:, 0], q[:, 1], color="0.6", lw=3, label="demonstrations" if d == 0 else None)
    ax.plot(r[:, 0], r[:, 1], "k--", lw=1, label="reproductions" if d == 0 else None)
ax.set_aspect("equal", adjustable="datalim")
ax.set_xlabel("x (mm)")
ax.set_ylabel("y (mm)")
ax.set_title(f"LASA {SHAPE}: {many.n_demos} demonstrations, one basis per DoF")
ax.legend()

# %% [markdown]
# `drake-dmp bench learning` runs this comparison on all 30 LASA shapes for
# N = 3 ... 15 and against the peers movement-primitives and pydmps (the paper's Table 2).
