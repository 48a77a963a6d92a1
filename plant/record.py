"""The per-step record of a run: one row of :data:`SERIES` per plant step.

One function, :func:`step_row`, for both plants (the Python loop of :mod:`plant.runner` and the
compiled one of :mod:`plant.compiled`), so the two record the same quantities the same way.
"""

from __future__ import annotations

from plant.physics import PlantState, Truth

__all__ = ["SERIES", "step_row"]

#: the per-step record of a run, in row order
SERIES = ("t_s", "accel_m_s2", "v_m_s", "omega_e_rad_s", "omega_t_rad_s", "omega_w_rad_s",
          "engine_torque_nm", "pedal_pct", "clutch_torque_nm", "shaft_torque_nm",
          "clamp_force_n", "clamp_cmd_n", "slip_rad_s", "clutch_loss_w", "locked",
          "backlash_contact")


def step_row(st: PlantState, tr: Truth, pedal_pct: float, clamp_cmd_n: float,
             lock_force_n: float) -> tuple[float, ...]:
    """The row of the step that ended in ``st`` (all floats, :data:`SERIES` order); "locked"
    counts only a clutch locked at (nearly) full clamp, the KPIs' relock."""
    return (st.t_s, tr.accel_m_s2, st.v_m_s, st.omega_e_rad_s, st.omega_t_rad_s,
            st.omega_w_rad_s, tr.engine_torque_nm, pedal_pct, tr.clutch_torque_nm,
            tr.shaft_torque_nm, st.clamp_force_n, clamp_cmd_n, tr.slip_rad_s, tr.clutch_loss_w,
            1.0 if st.locked and st.clamp_force_n >= lock_force_n else 0.0,
            float(tr.backlash_contact))
