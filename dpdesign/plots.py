"""Figures (matplotlib).  Every function takes ``ax=None`` and returns the Axes.

They reproduce the paper's Figs 2-7 from a :class:`~dpdesign.verify.VerificationReport`
(observation errors, consensus errors, histograms of ``theta_1^a(k)`` under y and y')
and add the rate fit and the per-agent privacy loss.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_observer_errors", "plot_consensus_errors", "plot_histograms", "plot_rate_fit", "plot_privacy_loss", "plot_tightness"]


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def plot_observer_errors(report, ax=None):
    """Mean-square observation error ``E sum_i ||x_i - xhat_i||^2`` per step (Figs 2 and 5)."""
    ax = _axes(ax)
    ax.semilogy(report.consensus.observer_error)
    ax.set(xlabel="k", ylabel="mean-square observation error", title="Observation errors")
    return ax


def plot_consensus_errors(report, ax=None):
    """Mean-square consensus error ``E sum_i ||x_i - mean x||^2`` per step (Figs 3 and 6)."""
    ax = _axes(ax)
    ax.semilogy(report.consensus.ms_error)
    ax.set(xlabel="k", ylabel="mean-square consensus error", title="Consensus errors")
    return ax


def plot_histograms(report, ax=None, bins: int = 40):
    """Histograms of ``theta_1^a(k)`` under y and y' (Figs 4 and 7)."""
    ax = _axes(ax)
    a, b = report.audit_samples
    ax.hist(a, bins=bins, alpha=0.6, label="y", density=True)
    ax.hist(b, bins=bins, alpha=0.6, label="y'", density=True)
    ax.set(xlabel=f"theta_1^a(k), k = {report.privacy.audit_step}", ylabel="density", title="Broadcasts under adjacent outputs")
    ax.legend()
    return ax


def plot_rate_fit(report, ax=None):
    """``log ms_error`` with the fitted empirical rate and the rate of Theorem mscr1."""
    ax = _axes(ax)
    ms = report.consensus.ms_error
    k = np.arange(ms.size)
    ax.semilogy(k, ms, label="Monte Carlo")
    k0 = ms.size // 2
    ax.semilogy(k[k0:], ms[k0] * report.consensus.empirical_rate ** (2 * (k[k0:] - k0)), "--",
                label=f"fit: rate {report.consensus.empirical_rate:.4f}")
    ax.semilogy(k[k0:], ms[k0] * report.consensus.theoretical_rate ** (2 * (k[k0:] - k0)), ":",
                label=f"Theorem mscr1: {report.consensus.theoretical_rate:.4f}")
    ax.set(xlabel="k", ylabel="mean-square consensus error", title="Convergence rate")
    ax.legend()
    return ax


def plot_privacy_loss(design, ax=None):
    """Per-agent epsilon_i under the sound accountant and the paper's closed form."""
    ax = _axes(ax)
    i = np.arange(design.network.N)
    ax.bar(i - 0.2, design.epsilon_i_tight, width=0.4, label="tight (sound)")
    ax.bar(i + 0.2, np.nan_to_num(design.epsilon_i_paper), width=0.4, label="paper")
    if design.eps_star:
        ax.axhline(design.eps_star, color="k", ls="--", label="eps_star")
    ax.set(xlabel="agent", ylabel="epsilon_i", title="Privacy loss per agent")
    ax.legend()
    return ax


def plot_tightness(report, ax=None):
    """The tightness certificate: per agent class, the interval [worst pair found, sound epsilon].

    The exact worst adjacent pair of each class lies in its interval; the claimed epsilon is
    marked, so a claim below the interval's left end is beaten by a pair.
    """
    ax = _axes(ax)
    rows = report.privacy.tightness
    x = np.arange(len(rows))
    lo = np.array([r.worst_found for r in rows])
    hi = np.array([r.sound_epsilon for r in rows])
    ax.vlines(x, lo, hi, lw=6, alpha=0.5, label="[worst pair found, sound epsilon]")
    ax.plot(x, lo, "v", label="worst pair found")
    ax.plot(x, hi, "^", label="sound epsilon (epsilon_i_tight)")
    ax.plot(x, [r.claimed_epsilon for r in rows], "k_", ms=14, label="claimed epsilon_i")
    ax.set_xticks(x, [f"{r.agents[0]}" + ("+" if len(r.agents) > 1 else "") for r in rows])
    gaps = np.array([r.gap for r in rows])
    n = report.privacy.total_classes
    ax.set(xlabel="agent class (first agent)", ylabel="epsilon",
           title=f"Tightness per agent class ({len(rows)} of {n} searched): median gap {100 * np.median(gaps):.1f}%")
    ax.legend(fontsize="small")
    return ax
