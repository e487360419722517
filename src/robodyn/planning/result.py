"""Plan: the result of a trajectory optimisation, with its solver record, files and plots.

Arrays are knot-major: t (K,) s, q (K, nq), v (K, nv), a (K, nv), tau (K, nv) in N m or N.
Hermite-Simpson plans add the interval midpoints (K-1, .); contact plans add per-contact normal
and friction forces (K, nc) in N and gaps (K, nc) in m.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import read_npz, write_npz

Array = np.ndarray


@dataclass
class Solve:
    """One IPOPT run: its status string, iterations, wall time (s) and relaxation eps (contact)."""

    status: str
    success: bool
    iterations: int
    seconds: float
    eps: float = float("nan")
    objective: float = float("nan")
    evaluation_seconds: float = float("nan")  # of it, in the NLP's functions and derivatives (CasADi's count)


@dataclass
class Plan:
    """An optimised trajectory; `solves` lists each IPOPT run (one, or one per relaxation step)."""

    model_name: str
    method: str
    t: Array
    q: Array
    v: Array
    a: Array
    tau: Array
    joint_names: tuple[str, ...] = ()
    midpoints: dict[str, Array] = field(default_factory=dict)  # q, v, a, tau at the interval midpoints
    contact_names: tuple[str, ...] = ()
    normal_force: Array | None = None  # (K, nc) N
    friction_force: Array | None = None  # (K, nc) N, along each contact's tangent
    gap: Array | None = None  # (K, nc) m
    solves: list[Solve] = field(default_factory=list)
    cost: float = float("nan")
    metrics: dict[str, float] = field(default_factory=dict)  # defects, complementarity, replay errors

    @property
    def success(self) -> bool:
        return bool(self.solves) and all(s.success for s in self.solves)

    @property
    def status(self) -> str:
        return self.solves[-1].status if self.solves else "not solved"

    @property
    def iterations(self) -> int:
        return sum(s.iterations for s in self.solves)

    @property
    def seconds(self) -> float:
        return sum(s.seconds for s in self.solves)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def torque(self, t: float) -> Array:
        """The planned torque (nv,) at time t (s): linear between knots (trapezoidal), quadratic
        through knots and midpoints (Hermite-Simpson), held from the right knot (backward Euler)."""
        K = len(self.t)
        h = self.duration / (K - 1)
        s = min(max((t - self.t[0]) / h, 0.0), K - 1 - 1e-12)
        k, r = int(s), s - int(s)
        u0, u1 = self.tau[k], self.tau[k + 1]
        if self.method == "backward-euler":
            return u1.copy()
        if self.method == "hermite-simpson":
            uc = self.midpoints["tau"][k]  # the mean of u0 and u1 for a first-order hold: linear again
            return 2 * (r - 0.5) * (r - 1) * u0 - 4 * r * (r - 1) * uc + 2 * r * (r - 0.5) * u1
        return (1 - r) * u0 + r * u1

    def arrays(self) -> dict[str, Array]:
        """The plan as named arrays (what save writes to .npz): knots, solves, contact forces, metrics."""
        out = {"t": self.t, "q": self.q, "v": self.v, "a": self.a, "tau": self.tau,
               "iterations": np.array([s.iterations for s in self.solves]),
               "seconds": np.array([s.seconds for s in self.solves]),
               "eps": np.array([s.eps for s in self.solves]),
               "success": np.array([s.success for s in self.solves]),
               "status": np.array([s.status for s in self.solves], dtype="U64"),
               "cost": np.array(self.cost), "method": np.array(self.method), "model": np.array(self.model_name),
               "joint_names": np.array(self.joint_names, dtype="U64")}
        out.update({f"mid_{k}": x for k, x in self.midpoints.items()})
        if self.normal_force is not None:
            out.update(normal_force=self.normal_force, friction_force=self.friction_force, gap=self.gap,
                       contact_names=np.array(self.contact_names, dtype="U64"))
        out.update({f"metric_{k}": np.array(x) for k, x in self.metrics.items()})
        return out

    def save(self, path: str | os.PathLike) -> Path:
        """Write the plan as an .npz archive, atomically (no pickled objects)."""
        return write_npz(path, **self.arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Plan:
        """A Plan read back from a .npz written by save; DataError for a missing or incomplete file."""
        z = read_npz(path, required=("t", "q", "v", "a", "tau", "method"))
        solves = [Solve(str(st), bool(ok), int(it), float(sec), float(e)) for st, ok, it, sec, e in
                  zip(z["status"], z["success"], z["iterations"], z["seconds"], z["eps"], strict=True)]
        has_contact = "normal_force" in z
        return cls(str(z["model"]), str(z["method"]), z["t"], z["q"], z["v"], z["a"], z["tau"],
                   tuple(str(n) for n in z.get("joint_names", ())),
                   {k[4:]: x for k, x in z.items() if k.startswith("mid_")},
                   tuple(str(n) for n in z["contact_names"]) if has_contact else (),
                   z.get("normal_force"), z.get("friction_force"), z.get("gap"), solves, float(z["cost"]),
                   {k[7:]: float(x) for k, x in z.items() if k.startswith("metric_")})

    def summary(self, skip: tuple[str, ...] = ()) -> str:
        """Status, iterations, time, cost and the metrics (except those starting with one of `skip`)."""
        lines = [f"{self.model_name}: {self.method} collocation, {len(self.t)} knots over {self.duration:.3g} s; "
                 f"IPOPT {self.status} after {self.iterations} iterations in {self.seconds:.2f} s "
                 f"({len(self.solves)} solve{'s' if len(self.solves) != 1 else ''}); cost {self.cost:.6g}"]
        if len(self.solves) > 1:
            lines.append("relaxation: " + ", ".join(f"eps {s.eps:.0e}: {s.iterations} it" for s in self.solves))
        for k, x in self.metrics.items():
            if k.startswith(skip):
                continue
            lines.append(f"  {k.replace('_', ' ')}: {x:.3g}")
        return "\n".join(lines)

    def plot(self, out_dir: str | os.PathLike, prefix: str = "") -> list[Path]:
        """states.png, torques.png and (contact plans) contact_forces.png in out_dir."""
        from .._plots import joint_grid, save_png

        out, files = Path(out_dir), []
        names = self.joint_names or tuple(f"dof {i}" for i in range(self.v.shape[1]))
        nv = len(names)
        fig, axes = joint_grid(nv, per_row=4)
        for i, ax in enumerate(axes[:nv]):
            ax.plot(self.t, self.q[:, i], "o-", ms=2, label="q")
            ax.plot(self.t, self.v[:, i], "s--", ms=2, label="v")
            ax.set_title(names[i], fontsize=8)
        axes[0].legend(fontsize=7)
        fig.suptitle("planned states (rad, rad/s or m, m/s) against time (s)", fontsize=9)
        fig.tight_layout()
        files.append(save_png(fig, out / f"{prefix}states.png"))
        fig, axes = joint_grid(nv, per_row=4)
        for i, ax in enumerate(axes[:nv]):
            ax.plot(self.t, self.tau[:, i], "o-", ms=2)
            ax.set_title(names[i], fontsize=8)
        fig.suptitle("planned torques / forces (N m or N) against time (s)", fontsize=9)
        fig.tight_layout()
        files.append(save_png(fig, out / f"{prefix}torques.png"))
        if self.normal_force is not None:
            from .._plots import pyplot

            fig, (a1, a2) = pyplot().subplots(2, 1, figsize=(7, 5), sharex=True)
            for j, name in enumerate(self.contact_names):
                a1.plot(self.t, self.normal_force[:, j], "o-", ms=2, label=f"{name} normal")
                a1.plot(self.t, self.friction_force[:, j], "--", label=f"{name} friction")
                a2.plot(self.t, self.gap[:, j], "o-", ms=2, label=name)
            a1.set_ylabel("force (N)")
            a2.set_ylabel("gap (m)")
            a2.set_xlabel("time (s)")
            a1.legend(fontsize=6)
            a2.legend(fontsize=6)
            fig.tight_layout()
            files.append(save_png(fig, out / f"{prefix}contact_forces.png"))
        return files
