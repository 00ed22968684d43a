"""COC exactly as the reference implementation behaves (REFERENCE-IMPLEMENTATION S8.3): the faithful copy.

Each step n, with the previous output τ_{n-1} and error e_{n-1} (zero at n = 1):

1. J_n = e_{n-1}ᵀ Q e_{n-1} + R ‖τ_{n-1}‖² + e_nᵀ P e_n (P the CARE solution, R the scalar LQR weight).
2. L_n = -2 (R τ_{n-1} + BᵀP e_n)ᵀ G⁻¹ BᵀP with G = R + BᵀPB, **R added to every entry** (MATLAB's scalar +
   matrix): this quirk is what makes det(L) large enough for the 1e-75 threshold to ever be crossed.
3. While fewer than `window` (12) entries are stored: warm-up, τ = -K e (or zero thrust in the [INC] variant).
4. Afterwards the last 12 rows L and values J form L_win (12×12), J_win; if the **signed** det(L_win) < ε the
   separation is off (x_δ = 0), else x_δ = pinv(L_win) J_win, clipped component-wise to |x_δ,j| ≤ |e_j|.
5. x_ε = e - x_δ; τ_δ = SMC(state, ẽ = x_δ) when on, else 0; τ = τ_δ - K x_ε.

In practice the clip makes x_δ ∈ {0, e}: COC switches between pure SMC and pure LQR.
"""

import numpy as np

from autopilot.control.smc import SMC
from autopilot.control.step import ControlStep, tracking_error


class COCPaper:
    name = "coc-paper"

    def __init__(
        self,
        K: np.ndarray,
        P: np.ndarray,
        B: np.ndarray,
        Q: np.ndarray,
        r_weight: float,
        smc: SMC,
        window: int = 12,
        det_threshold: float = 1e-75,
        warmup: str = "lqr",
    ):
        if warmup not in ("lqr", "zero"):
            raise ValueError("warmup must be 'lqr' or 'zero'")
        self.K, self.P, self.Q, self.r = K, P, Q, float(r_weight)
        self._minus_K = -K  # once, not per step
        self.smc = smc
        self.window, self.det_threshold, self.warmup = int(window), float(det_threshold), warmup
        BtP = B.T @ P
        G = self.r + BtP @ B  # scalar broadcast, as coded
        self._BtP = BtP
        self._H = np.linalg.solve(G, BtP)  # G⁻¹ BᵀP (6×12)
        self.reset()

    def reset(self) -> None:
        self._tau_prev = np.zeros(6)
        self._e_prev = np.zeros(12)
        # The windows, oldest row first (the row order sets det's sign); `_stored` rows are filled.
        self._J_win = np.zeros(self.window)
        self._L_win = np.zeros((self.window, 12))
        self._stored = 0

    def _remember(self, j_k: float, l_k: np.ndarray) -> None:
        """Append J_k and L_k to the windows, dropping the oldest entry once they are full."""
        if self._stored < self.window:
            i = self._stored
            self._stored += 1
        else:
            self._J_win[:-1] = self._J_win[1:]
            self._L_win[:-1] = self._L_win[1:]
            i = self.window - 1
        self._J_win[i] = j_k
        self._L_win[i] = l_k

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        tau_prev, e_prev = self._tau_prev, self._e_prev
        j_k = float(e_prev @ self.Q @ e_prev + self.r * (tau_prev @ tau_prev) + e @ self.P @ e)
        l_k = -2.0 * (self.r * tau_prev + self._BtP @ e) @ self._H
        warming_up = self._stored < self.window
        self._remember(j_k, l_k)
        det, active = 0.0, False
        x_delta = np.zeros(12)
        if warming_up:
            tau = self._minus_K @ e if self.warmup == "lqr" else np.zeros(6)
            out = ControlStep(tau, x_delta, e, np.zeros(6), tau, j_k, det, active)
        else:
            det = float(np.linalg.det(self._L_win))
            if det >= self.det_threshold:
                active = True
                x_delta = np.linalg.pinv(self._L_win) @ self._J_win
                clip = np.abs(x_delta) > np.abs(e)
                x_delta[clip] = e[clip]
            x_eps = e - x_delta
            tau_delta = self.smc.force(x12, x_delta) if active else np.zeros(6)
            tau_eps = self._minus_K @ x_eps
            out = ControlStep(tau_delta + tau_eps, x_delta, x_eps, tau_delta, tau_eps, j_k, det, active)
        self._tau_prev, self._e_prev = out.tau, e
        return out
