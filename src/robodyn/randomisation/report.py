"""The sweep report: report.md with the success rate, worst worlds, sensitivity table and PNG plots
(metric distribution, metric against the most influential parameters, success against each,
sensitivity bars)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import atomic_write_text
from .._plots import joint_grid, pyplot, save_png
from ..info import markdown_table
from .analysis import Sensitivity, sensitivity, success_by_parameter
from .sweep import SweepResult

TOP = 6  # parameters plotted


def _finite(x: np.ndarray) -> np.ndarray:
    return x[np.isfinite(x)]


def plot_distribution(result: SweepResult, path: Path) -> Path:
    fig, ax = pyplot().subplots(figsize=(6, 3.5))
    m = _finite(result.metric)
    ok = result.success[np.isfinite(result.metric)]
    bins = np.histogram_bin_edges(m, bins=30) if m.size else 10
    ax.hist([m[ok], m[~ok]], bins=bins, stacked=True, label=["success", "failure"], color=["tab:green", "tab:red"])
    ax.set_xlabel(result.meta["metric"])
    ax.set_ylabel("worlds")
    ax.legend()
    ax.set_title(f"{result.meta['scenario']}: {result.n} worlds")
    fig.tight_layout()
    return save_png(fig, path)


def _parameter_grid(names: list[str]):
    """One panel per parameter, three to a row, each with its own x axis."""
    return joint_grid(max(len(names), 1), panel_width=4.0, per_row=3, panel_height=3.0, sharex=False)


def plot_scatter(result: SweepResult, names: list[str], path: Path) -> Path:
    fig, axes = _parameter_grid(names)
    m = result.metric
    for ax, name in zip(axes, names):
        x = result.columns[name].astype(float)
        ok = np.isfinite(m)
        ax.scatter(x[ok & result.success], m[ok & result.success], s=6, c="tab:green")
        ax.scatter(x[ok & ~result.success], m[ok & ~result.success], s=6, c="tab:red")
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel(result.meta["metric"], fontsize=8)
    for ax in axes[len(names):]:
        ax.axis("off")
    fig.tight_layout()
    return save_png(fig, path)


def plot_success(result: SweepResult, names: list[str], path: Path) -> Path:
    fig, axes = _parameter_grid(names)
    for ax, name in zip(axes, names):
        bins = success_by_parameter(result, name)
        centres = [0.5 * (b.low + b.high) for b in bins]
        rate = np.array([b.rate for b in bins])
        err = np.array([[b.rate - b.ci_low for b in bins], [b.ci_high - b.rate for b in bins]])
        ax.errorbar(centres, rate, yerr=err, fmt="o-", capsize=3)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel("success rate", fontsize=8)
    for ax in axes[len(names):]:
        ax.axis("off")
    fig.tight_layout()
    return save_png(fig, path)


def plot_sensitivity(rows: list[Sensitivity], path: Path) -> Path:
    rows = rows[:15]
    fig, ax = pyplot().subplots(figsize=(7, 0.35 * len(rows) + 1.2))
    y = np.arange(len(rows))
    ax.barh(y - 0.2, [abs(r.spearman) for r in rows], 0.4, label="|Spearman rho|")
    if any(np.isfinite(r.sobol) for r in rows):
        S = np.array([r.sobol for r in rows])
        err = np.array([[r.sobol - r.sobol_low for r in rows], [r.sobol_high - r.sobol for r in rows]])
        ax.barh(y + 0.2, S, 0.4, xerr=np.abs(err), label="Sobol first order (95 % CI)")
    ax.set_yticks(y, [r.parameter for r in rows], fontsize=7)
    ax.invert_yaxis()
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


def _g(x: float) -> str:
    return "" if not np.isfinite(x) else f"{x:.3g}"


def write_report(result: SweepResult, out_dir) -> Path:
    """Write report.md and its PNGs into out_dir; returns the report's path."""
    out = Path(out_dir)
    rows = sensitivity(result)
    top = [r.parameter for r in rows[:TOP]]
    plots = [plot_distribution(result, out / "metric_distribution.png"),
             plot_scatter(result, top, out / "metric_vs_parameters.png"),
             plot_success(result, top, out / "success_vs_parameters.png"),
             plot_sensitivity(rows, out / "sensitivity.png")]
    rate, lo, hi = result.success_rate()
    text = [f"# Randomisation sweep: {result.meta['scenario']}", "",
            f"{result.n} of {result.meta['n']} worlds; seed {result.meta['seed']}; design {result.meta['design']}; "
            f"robodyn {result.meta.get('robodyn_version')}; gains {result.meta.get('gains') or 'scenario defaults'}.", "",
            f"**Success rate: {100 * rate:.1f} %** (95 % Wilson interval {100 * lo:.1f} - {100 * hi:.1f} %); "
            f"{int(result.failed.sum())} worlds raised an error.", "", "## Worst worlds", "",
            "Replay one exactly: `robodyn.randomisation.SweepResult.load(out_dir).replay(index)`.", ""]
    worst = result.worst(8)
    text.append(markdown_table(["world", "seed", result.meta["metric"], "success", "error"],
                               [[r["index"], r["world_seed"], _g(float(r["metric"])), bool(r["success"]),
                                 (r.get("error") or "")[:80]] for r in worst]))
    text += ["", "## Sensitivity", "",
             "Spearman rank correlation of the metric with each parameter"
             + ("; Sobol first-order and total indices with 95 % bootstrap intervals." if
                any(np.isfinite(r.sobol) for r in rows) else " (Sobol indices need design = \"saltelli\")."), ""]
    text.append(markdown_table(["parameter", "Spearman rho", "p", "Sobol S1", "S1 95 %", "Sobol ST", "ST 95 %"],
                               [[r.parameter, _g(r.spearman), _g(r.p_value), _g(r.sobol),
                                 f"{_g(r.sobol_low)} - {_g(r.sobol_high)}" if np.isfinite(r.sobol) else "",
                                 _g(r.total), f"{_g(r.total_low)} - {_g(r.total_high)}" if np.isfinite(r.total)
                                 else ""] for r in rows]))
    text += ["", "## Success against parameters", ""]
    for name in top:
        bins = success_by_parameter(result, name)
        text.append(f"**{name}**: " + "; ".join(f"[{b.low:.3g}, {b.high:.3g}] {100 * b.rate:.0f} % (n {b.n})"
                                                for b in bins))
        text.append("")
    text += ["## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots] + [""]
    return atomic_write_text(out / "report.md", "\n".join(text))
