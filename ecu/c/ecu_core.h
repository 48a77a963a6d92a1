/*
 * The anti-shuffle ECU core in C99: a bit-exact twin of the Python core (ecu/core.py).
 *
 * One pure step per task period, ecu_step(state, inputs, cal, outputs): integers only
 * (int32_t state, int64_t intermediates), no floats, no dynamic memory, no recursion, no
 * library calls. Inputs and outputs are the DBC's raw values. The Python core is the
 * executable specification; the back-to-back tests hold the two equal field for field.
 *
 * Units (1 LSB): acceleration 0.001 rad/s^2, torque 1e-6 N m (uNm; engine torque 0.01 N m),
 * gain 0.1 N m s/rad, clamp force 0.1 N, slip 0.25 rpm, time in task periods.
 */
#ifndef ECU_CORE_H
#define ECU_CORE_H

#include <stdbool.h>
#include <stdint.h>

#define ECU_HIST_MAX 64 /* samples per history: the calibration limits keep within it */
/* the friction learnt, mu_c / mu_true in Q12, stays within 0.7 .. 1.4 (ecu/friction.py) */
#define ECU_FRICTION_SCALE_ONE_Q12 4096
#define ECU_FRICTION_SCALE_MIN_Q12 2867
#define ECU_FRICTION_SCALE_MAX_Q12 5734
/* the least torque the clutch must carry to teach the factor, 1e-6 N m (ecu/friction.py) */
#define ECU_FRICTION_TORQUE_MIN_UNM 10000000
#define ECU_GEARS_MAX 8 /* calibrated gears */

/* EcuMode (the DBC's values) */
#define ECU_MODE_INIT 0
#define ECU_MODE_IDLE 1
#define ECU_MODE_TIP_IN 2
#define ECU_MODE_TIP_IN_BACKLASH 3
#define ECU_MODE_TIP_OUT 4
#define ECU_MODE_REENGAGE 5
#define ECU_MODE_FAULT 6

typedef struct {
    int32_t gear;          /* GearEngaged raw */
    int32_t gf_q16;        /* desired accel per engine torque, mrad/s^2 per cNm, Q16 */
    int32_t gt_q16;        /* ... per load torque (subtracted), Q16 */
    int32_t ifn_q8;        /* If*n: uNm per mrad/s^2, Q8 */
    int32_t gain_scale_q8; /* the gains' factor in this gear, Q8 */
    int32_t slip_scale_q8; /* the slip-closing integral's factor, Q8 */
    int32_t jwn_q8;        /* Ic/n: uNm per mrad/s^2, Q8 */
    int32_t slip_target_q8; /* the micro-slip target's share in this gear, Q8 */
    int32_t slip_release_q8; /* its fall's rate re-engaging, a factor on slip_release_q16, Q8 */
    int32_t control_cut_q8;  /* the control phase's cuts in this gear, Q8 */
    int32_t tip_out_start_q8; /* a tip-out's feed-forward start here, a factor on the law's, Q8 */
    int32_t tip_out_ramp_q8;  /* ... and its ramp's rate, Q8 */
    int32_t close_du_q8;      /* the re-engagement offset's share in a planned closing, Q8 */
    int32_t close_j_q8;       /* the slip's inertia over If, Jc / (If + Jc), Q8 */
    int32_t close_up_q8;      /* the planned closing's rate rise here, on close_up_steps, Q8 */
} ecu_gear_cal_t;

/* The calibration: the fields of ecu.calibration.Calibration (same names, same units). */
typedef struct {
    int32_t task_period_us;
    int32_t n_gears;
    ecu_gear_cal_t gears[ECU_GEARS_MAX];
    int32_t accel_window_steps;
    int32_t accel_gain_q8;
    int32_t rolling_torque_cnm;
    int32_t aero_q40;
    int32_t grade_q8;
    int32_t gain_tip_in;
    int32_t gain_backlash;
    int32_t gain_tip_out;
    int32_t gain_max;
    int32_t schedule;
    int32_t gain_form;
    int32_t sched_nobl_k0;
    int32_t sched_nobl_steps;
    int32_t sched_nobl_slope_q8;
    int32_t sched_bl_k0;
    int32_t sched_bl_steps;
    int32_t sched_bl_slope_q8;
    int32_t dt_q8;
    int32_t clamp_per_unm_q32;
    int32_t clamp_max_raw;
    int32_t mu_c_milli;
    int32_t pedal_window_steps;
    int32_t pedal_rate_threshold_raw;
    int32_t debounce_steps;
    int32_t backlash_accel_threshold;
    int32_t control_steps;
    int32_t tip_out_margin_q8;
    int32_t torque_settled_cnm;
    int32_t torque_follow_cnm;
    int32_t reengage_du_max;
    int32_t reengage_du_min;
    int32_t reengage_slip_low_raw;
    int32_t reengage_du_rate;
    int32_t lock_slip_raw;
    int32_t lock_confirm_steps;
    int32_t clamp_ramp_raw;
    int32_t reengage_escalate_steps;
    int32_t reengage_timeout_steps;
    int32_t recover_steps;
    int32_t law;
    int32_t idle_margin_q8;
    int32_t idle_offset_unm;
    int32_t idle_form;
    int32_t tip_out_debounce_steps;
    int32_t ff_start_q8;
    int32_t ff_ramp_q16;
    int32_t ff_rise_unm;          /* a tip-in's feed-forward rise per period, 1e-6 N m (0: ramp) */
    int32_t ff_start_tip_out_q8;
    int32_t ff_ramp_tip_out_q16;
    int32_t slip_target_raw;
    int32_t slip_kp_unm;
    int32_t slip_release_q16;
    int32_t slip_push_max_q8;
    int32_t slip_push_ahead_q8;
    int32_t control_knee_cnm;
    int32_t control_cnm_per_step;
    int32_t control_min_steps;
    int32_t actuator_kf_q8;
    int32_t servo_gate_q8;
    int32_t servo_evidence_raw;
    int32_t close_rate_control_raw;
    int32_t close_rate_reengage_raw;
    int32_t close_rate_rise_q8;
    int32_t close_plan_steps;
    int32_t close_start_steps;
    int32_t close_up_steps;
    int32_t close_land_steps;
    int32_t close_du_slew_steps;
    int32_t close_slow_excess_q12;
    int32_t close_plan_slow_steps;
    int32_t close_slow_q8;
    int32_t close_slow_from_q8;
    int32_t close_weak_excess_q12;
    int32_t close_weak_span_q12;
    int32_t close_kp_unm;
    int32_t close_kp_quick_unm;
    int32_t close_quick_lag_q8;
    int32_t close_quick_q8;
    int32_t lock_exact_raw;
    int32_t lock_settle_steps;
    int32_t friction_rate_q8;
    int32_t friction_slip_min_raw;
    int32_t friction_if_unm;
    int32_t friction_stribeck_q16;
    int32_t friction_deadband_q12;
    int32_t friction_hedge_q12;
} ecu_cal_t;

/* Raw DBC values and their validity (the receiver's checks). */
typedef struct {
    int32_t pedal_raw;
    int32_t engine_speed_raw;
    int32_t engine_torque_raw;
    int32_t wheel_fl_raw;
    int32_t wheel_fr_raw;
    int32_t trans_speed_raw;
    int32_t gear_raw;
    int32_t grade_raw;
    int32_t clamp_actual_raw;
    int32_t actuator_status_raw;
    bool pedal_ok;
    bool engine_ok;
    bool wheels_ok;
    bool trans_ok;
    bool grade_ok;
    bool actuator_ok;
} ecu_inputs_t;

/* Raw values for CLUTCH_REQ, CLUTCH_STATUS and CLUTCH_DIAG. */
typedef struct {
    int32_t clamp_force_req_raw;
    int32_t intervention;
    int32_t mode;
    int32_t fault_pedal;
    int32_t fault_engine;
    int32_t fault_wheel_speed;
    int32_t fault_transmission;
    int32_t fault_gradient;
    int32_t fault_actuator;
    int32_t gain_raw;
    int32_t clutch_torque_cmd_raw;
    int32_t accel_desired_raw;
    int32_t accel_measured_raw;
    int32_t slip_raw;
    int32_t implausible_events;
} ecu_outputs_t;

/* Everything the ECU remembers between steps: ecu.core.EcuState, histories oldest first. */
typedef struct {
    int32_t mode;
    int32_t steps;
    int32_t n_wheel;
    int32_t wheel_hist[ECU_HIST_MAX];
    int32_t n_pedal;
    int32_t pedal_hist[ECU_HIST_MAX];
    int32_t debounce;
    int32_t gain;
    int32_t integ;
    int32_t tc_unm;
    int32_t reengage_du;
    int32_t clamp_raw;
    int32_t lock_count;
    bool ramping;
    int32_t good_count;
    int32_t filled;
    int32_t tf_prev_cnm;
    int32_t event_mode;
    int32_t event_steps;
    bool feedforward;
    int32_t n_torque;
    int32_t torque_hist[ECU_HIST_MAX];
    int32_t implausible;
    int32_t ff_start_unm;
    int32_t clamp_seen_raw;  /* ClampForceActual last period of an event (0.1 N; -1: none) */
    int32_t clamp_sent_raw;  /* the clamp request sent last period (0.1 N) */
    int32_t clamp_moved_raw; /* the actuator's response sums (0.1 N, halved together) */
    int32_t clamp_lag_raw;
    int32_t slip_prev_raw;   /* the slip last period (0.25 rpm): how fast it closes */
    int32_t speed_prev_raw;  /* EngineSpeed last period (0.25 rpm; -1: invalid) */
    int32_t friction_scale_q12; /* mu_c / the friction learnt, Q12 (4096: as calibrated) */
    int32_t event_tf_cnm;    /* engine torque before the event (the torque window's oldest) */
    bool event_slipped;      /* the clutch slipped in this event (friction.py hedged) */
    int32_t close_from_raw;  /* the slip's magnitude entering REENGAGE (0.25 rpm) */
    int32_t close_p_unm;     /* the plan's P-term last period (1e-6 N m) */
} ecu_state_t;

/* Power-up state: INIT at full clamp. Returns false if the calibration's windows do not fit
 * ECU_HIST_MAX (the state is then left unset). */
bool ecu_init(ecu_state_t *st, const ecu_cal_t *cal);

/* One task period: the new state in place, the outputs in *out. */
void ecu_step(ecu_state_t *st, const ecu_inputs_t *in, const ecu_cal_t *cal,
              ecu_outputs_t *out);

#endif /* ECU_CORE_H */
