"""Kohl and Stone's finite-difference policy gradient (ICRA 2004) in the
normalised gene box (:mod:`zmpgait.evolution.optimizers`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from zmpgait.evolution.box_search import _BoxSearch, _is_num, _need


class PolicyGradient(_BoxSearch):
    """Kohl & Stone's policy gradient (N. Kohl, P. Stone, "Policy gradient
    reinforcement learning for fast quadrupedal locomotion", ICRA 2004), which
    learned a fast AIBO ERS-210 walk on the physical robots.

    Each iteration evaluates ``t`` policies ``R_i = π + Δ_i`` near the current
    policy ``π`` (which is not itself evaluated), each ``Δ_ij`` drawn at random
    from ``+ε, 0, -ε``; for every parameter ``j`` the scores are averaged over
    the policies in each of the three groups (``Avg+ε``, ``Avg+0``, ``Avg-ε``),
    and the adjustment is ``A_j = 0`` where ``Avg+0`` beats both others, else
    ``Avg+ε - Avg-ε``; ``A`` is normalised and scaled by the step size ``η``:
    ``π ← π + η A / |A|``.

    The paper's constants: t = 15 policies per iteration, a hand-chosen
    ``ε_j`` per parameter, small against the parameter (12 parameters in their
    own units, cm and fractions of a cycle), and η = 2 "to offset the
    relatively small values of ε"; each policy evaluated three times and
    averaged (``[objective] repeats = 3`` here). Normalised to the gene box:
    t = 15, ε = 0.05 of every gene's range (the GA's ``init_sigma``), and
    η = 0.1, twice ε, as the length of the step in the normalised box.
    Perturbed policies and steps are clipped into the box. An invalid policy
    (``-inf``) scores the iteration's lowest valid score minus the valid
    scores' spread (1 where they do not spread); an iteration without a valid
    policy takes no step, nor does a group with no policy (``A_j = 0``). The
    feasibility screen redraws a policy's signs.
    """

    kind = "policy-gradient"

    def __init__(self, low: NDArray, high: NDArray, seed: NDArray, budget: int,
                 policies: int = 15, epsilon: float = 0.05, step: float = 0.1,
                 **kw: Any) -> None:
        super().__init__(low, high, seed, budget, **kw)
        self.policies = int(policies)
        self.epsilon = float(epsilon)
        self.step = float(step)
        self.policy = self.seed_z.copy()  # π, normalised

    @property
    def round_size(self) -> int:
        return self.policies

    def _perturbed(self, signs: NDArray) -> NDArray[np.float64]:
        return np.clip(self.policy + signs * self.epsilon, 0.0, 1.0)

    def _draw(self, k: int) -> dict[str, Any]:
        def signs(m: int) -> list[NDArray]:
            return list(self.rng.integers(-1, 2, size=(m, self.n)))

        rows = self._screen(signs(k), signs, self._perturbed)
        return {"z": [self._perturbed(s) for s in rows], "signs": np.array(rows)}

    def _update(self, asked: dict[str, Any], fitness: NDArray) -> None:
        f = np.asarray(fitness, float).copy()
        ok = np.isfinite(f)
        if not ok.any():
            return
        low, spread = f[ok].min(), f[ok].max() - f[ok].min()
        f[~ok] = low - (spread if spread > 0 else 1.0)
        signs = asked["signs"]
        adjust = np.zeros(self.n)
        for j in range(self.n):
            plus, zero, minus = (signs[:, j] == 1), (signs[:, j] == 0), (signs[:, j] == -1)
            if not plus.any() or not minus.any():
                continue
            avg_plus, avg_minus = f[plus].mean(), f[minus].mean()
            if zero.any():
                avg_zero = f[zero].mean()
                if avg_zero > avg_plus and avg_zero > avg_minus:
                    continue
            adjust[j] = avg_plus - avg_minus
        norm = float(np.linalg.norm(adjust))
        if norm > 0:
            self.policy = np.clip(self.policy + self.step * adjust / norm, 0.0, 1.0)

    def _own_state(self) -> dict[str, Any]:
        return {"policy": self.policy.tolist()}

    def _check_own_state(self, state: dict[str, Any]) -> Any:
        p = state.get("policy")
        _need(isinstance(p, list) and len(p) == self.n and all(_is_num(v) for v in p)
              and all(0.0 <= v <= 1.0 for v in p),
              f"ga.policy: {self.n} numbers in [0, 1] (the normalised policy) expected")
        return np.array(p, float)

    def _set_own_state(self, own: Any) -> None:
        self.policy = own
