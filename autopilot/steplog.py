"""The per-step CSV log: one row per control step, shared by `tidehold-experiment` and the SITL's `--log`.

The leading columns are fixed, so logs of the experiment and of the SITL compare line by line:
step (the iteration n, from 1), t (sim time at the start of the step, s), the tracking error e = x - x_ref
(world NED position m, zyx Euler angles rad, body FRD velocities m/s and rad/s), the generalised force τ
(body FRD, N and N·m), the thruster forces F1…F8 (N) and the step cost J_step. The controllers' internals
(`INTERNAL_COLUMNS`, see `autopilot.control.step.ControlStep`) follow when the writer knows them.

Floats are written with `repr`, the shortest text that reads back to the same double.
"""

from pathlib import Path

ERROR_COLUMNS = ["e_x", "e_y", "e_z", "e_phi", "e_theta", "e_psi", "e_u", "e_v", "e_w", "e_p", "e_q", "e_r"]
TAU_COLUMNS = ["tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N"]
THRUST_COLUMNS = [f"F{i}" for i in range(1, 9)]
LEADING_COLUMNS = ["step", "t", *ERROR_COLUMNS, *TAU_COLUMNS, *THRUST_COLUMNS, "J_step"]
INTERNAL_COLUMNS = [
    *(f"xdelta_{c[2:]}" for c in ERROR_COLUMNS),
    *(f"xeps_{c[2:]}" for c in ERROR_COLUMNS),
    *(f"taudelta_{c[4:]}" for c in TAU_COLUMNS),
    *(f"taueps_{c[4:]}" for c in TAU_COLUMNS),
    "J_k",
    "det_L",
    "active",
    *(f"dhat_{c[4:]}" for c in TAU_COLUMNS),
    *(f"weight_{c[4:]}" for c in TAU_COLUMNS),
]
COLUMNS = LEADING_COLUMNS + INTERNAL_COLUMNS
INTEGER_COLUMNS = frozenset({"step", "active", "armed"})  # counters and flags, written as integers


def step_row(step: int, t_s: float, out, thrust_n, q_weights, r_weight: float) -> list[float]:
    """One row of `COLUMNS` for control step `step` at sim time t_s [s]: the controller step `out` (an
    `autopilot.control.step.ControlStep`), the thrust commands thrust_n [N], and J_step = eᵀQe + R‖τ‖²
    with Q = diag(q_weights) (12,) and R = r_weight."""
    e = out.x_delta + out.x_eps
    j_step = e @ (q_weights * e) + r_weight * (out.tau @ out.tau)
    return [
        step, t_s, *e, *out.tau, *thrust_n, j_step,
        *out.x_delta, *out.x_eps, *out.tau_delta, *out.tau_eps, out.j_k, out.det, out.active,
        *out.disturbance, *out.weight,
    ]


class StepLog:
    """A CSV file of `columns` (all of `COLUMNS` by default), written row by row.

    Use as a context manager, or call `close()`::

        with StepLog(path, LEADING_COLUMNS) as log:
            log.write(row)

    Parameters
    ----------
    path : str or Path
        The file to (over)write.
    columns : list of str
        The header; `write` takes one value per column, in this order.
    """

    def __init__(self, path: str | Path, columns: list[str] = COLUMNS):
        self.columns = list(columns)
        self._is_int = [c in INTEGER_COLUMNS for c in self.columns]
        self._file = Path(path).open("w", newline="")  # noqa: SIM115 (open across writes, closed by close())
        self._file.write(",".join(self.columns) + "\n")

    def write(self, row) -> None:
        """Append one row: a sequence of numbers, one per column."""
        if len(row) != len(self.columns):
            raise ValueError(f"a row of {len(self.columns)} values expected, got {len(row)}")
        text = (
            str(int(v)) if is_int else repr(float(v)) for v, is_int in zip(row, self._is_int, strict=True)
        )
        self._file.write(",".join(text) + "\n")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "StepLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
