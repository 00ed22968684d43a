"""COC exactly as the reference implementation behaves (docs/reference.md, the COC): the faithful copy.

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
from autopilot.control.step import ZEROS_6, ZEROS_12, ControlStep, tracking_error

PINV_RCOND = 1e-15  # np.linalg.pinv's default: singular values below rcond·σ_max count as zero


def pinv_times(L: np.ndarray, J: np.ndarray) -> np.ndarray:
    """np.linalg.pinv(L) @ J bit for bit, at a lower cost, for L finite (m×n) and J (m,).

    numpy's own steps (the SVD, the cutoff, V Σ⁺ Uᵀ by the same products on the same layouts), without its
    wrapper's argument handling, and Σ⁺ in floats: on 12 values numpy's reduction and masked writes cost more
    than the divisions.
    """
    u, s, vt = np.linalg.svd(L, full_matrices=False)
    s_floats = s.tolist()
    cutoff = PINV_RCOND * max(s_floats)
    s_inv = np.array([1.0 / si if si > cutoff else 0.0 for si in s_floats])
    return np.matmul(vt.T, np.multiply(s_inv[:, None], u.T)) @ J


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
        q_diag = np.diag(Q)
        if not np.array_equal(Q, np.diag(q_diag)):
            raise ValueError("Q must be diagonal (the LQR weights q_diag)")
        self.K, self.P, self.Q, self.r = K, P, Q, float(r_weight)
        self._q_diag = q_diag.copy()  # e @ Q is exactly q ∘ e: eᵀQe as (q ∘ e)·e has the bits of e @ Q @ e
        self._minus_K = -K  # once, not per step
        self.smc = smc
        self.window, self.det_threshold, self.warmup = int(window), float(det_threshold), warmup
        BtP = B.T @ P
        G = self.r + BtP @ B  # scalar broadcast, as coded
        self._BtP = BtP
        # -2 G⁻¹ BᵀP (6×12): scaling by -2 is exact, so folding it in leaves L_k's bits as they were
        self._minus_2H = -2.0 * np.linalg.solve(G, BtP)
        self.reset()

    def reset(self) -> None:
        self._tau_prev = np.zeros(6)
        self._e_prev = np.zeros(12)
        # The windows as mirrored ring buffers: entry k is stored at row k mod w and again w rows below, so
        # the last w entries, oldest first (the row order sets det's sign), are always the contiguous rows
        # [k mod w, k mod w + w) of the buffer, and appending shifts no row.
        self._J_buf = np.zeros(2 * self.window)
        self._L_buf = np.zeros((2 * self.window, 12))
        self._stored = 0  # entries appended since the reset

    def applied(self, thrust_n: np.ndarray) -> None:
        """The thrust sent after a step: the reference's separation uses its own τ, not what was sent."""

    def _remember(self, j_k: float, l_k: np.ndarray) -> None:
        """Append J_k and L_k to the windows."""
        i = self._stored % self.window
        self._J_buf[i] = self._J_buf[i + self.window] = j_k
        self._L_buf[i] = self._L_buf[i + self.window] = l_k
        self._stored += 1

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        tau_prev, e_prev = self._tau_prev, self._e_prev
        # ndarray.dot throughout: the bits of @ at a lower call cost
        j_k = float(
            (self._q_diag * e_prev).dot(e_prev) + self.r * tau_prev.dot(tau_prev) + e.dot(self.P).dot(e)
        )
        l_k = (self.r * tau_prev + self._BtP.dot(e)).dot(self._minus_2H)
        warming_up = self._stored < self.window
        self._remember(j_k, l_k)
        if warming_up:
            tau = self._minus_K.dot(e) if self.warmup == "lqr" else ZEROS_6
            out = ControlStep(tau, ZEROS_12, e, ZEROS_6, tau, j_k)
        else:
            oldest = self._stored % self.window
            L_win = self._L_buf[oldest : oldest + self.window]
            det = float(np.linalg.det(L_win))
            if det >= self.det_threshold:
                x_delta = pinv_times(L_win, self._J_buf[oldest : oldest + self.window])
                x_delta = np.where(np.abs(x_delta) > np.abs(e), e, x_delta)  # the clip |x_δ,j| ≤ |e_j|
                x_eps = e - x_delta
                tau_delta = self.smc.force(x12, x_delta)
                tau_eps = self._minus_K.dot(x_eps)
                out = ControlStep(tau_delta + tau_eps, x_delta, x_eps, tau_delta, tau_eps, j_k, det, True)
            else:  # x_δ = 0: all of e is LQR's
                tau = self._minus_K.dot(e)
                out = ControlStep(tau, ZEROS_12, e, ZEROS_6, tau, j_k, det)
        self._tau_prev, self._e_prev = out.tau, e
        return out
