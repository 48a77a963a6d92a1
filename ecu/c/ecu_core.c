/*
 * The ECU core in C99, function for function the Python core's twin:
 *   fixed.py (sat_s32, clamp, mul_shift_round), signals.py, modes.py, controller.py, core.py.
 * Every intermediate is int64_t and stays below 2**62 in magnitude for any calibration the
 * Python calibration module accepts (ecu.calibration.LIMITS) and any raw inputs, so no
 * signed overflow can happen; values are narrowed to int32_t only after a clamp or a
 * saturation, where the Python core clamps or saturates.
 */
#include <stddef.h> /* NULL */

#include "ecu_core.h"

#define INT32_MAX_ 2147483647LL
#define INT32_MIN_ (-2147483647LL - 1LL)
#define TC_MAX_UNM 1000000000LL         /* 1000 N m */
#define INTEG_AFTER_LIMIT 1048576LL     /* 1 << 20 */
#define ACCEL_LIMIT 32767LL
#define WHEEL_DIFF_LIMIT 32767LL
#define TORQUE_OFFSET_RAW 1000LL        /* EngineTorqueActual: offset -100 N m */
#define SLIP_LIMIT 32767LL
#define SCHEDULE_PAPER 1
#define FORM_GAIN_AFTER 1
#define LAW_FEEDFORWARD 1
#define IDLE_LARGER 1                   /* calibration.py IDLE_LARGER */
#define IDLE_FLOOR_UNM 2000000LL        /* limits.py IDLE_FLOOR_UNM: 2 N m */

/* ---- fixed.py ---- */

static int64_t sat_s32(int64_t x)
{
    if (x > INT32_MAX_) {
        return INT32_MAX_;
    }
    if (x < INT32_MIN_) {
        return INT32_MIN_;
    }
    return x;
}

static int64_t clamp(int64_t x, int64_t lo, int64_t hi)
{
    if (x < lo) {
        return lo;
    }
    if (x > hi) {
        return hi;
    }
    return x;
}

static int64_t abs64(int64_t x)
{
    return (x >= 0) ? x : -x;
}

/* round(a*b / 2**shift), ties away from zero, saturated to int32; |a*b| < 2**62 */
static int64_t mul_shift_round(int64_t a, int64_t b, uint32_t shift)
{
    int64_t p = a * b;
    uint64_t magnitude;
    uint64_t half;
    uint32_t below;
    if (shift == 0U) {
        return sat_s32(p);
    }
    /* the magnitude is shifted unsigned (no shift of a signed value), then the sign put back */
    magnitude = (uint64_t)abs64(p);
    below = shift - 1U;
    half = (uint64_t)1U << below;
    magnitude = (magnitude + half) >> shift;
    return sat_s32((p >= 0) ? (int64_t)magnitude : -(int64_t)magnitude);
}

static int32_t narrow(int64_t x)
{
    return (int32_t)sat_s32(x);
}

/* ---- signals.py ---- */

static int64_t measured_accel(int64_t now, int64_t window_ago, const ecu_cal_t *cal)
{
    int64_t diff = clamp(now - window_ago, -WHEEL_DIFF_LIMIT, WHEEL_DIFF_LIMIT);
    return clamp(mul_shift_round(diff, cal->accel_gain_q8, 8), -ACCEL_LIMIT, ACCEL_LIMIT);
}

static int64_t load_torque_cnm(int64_t wheel_sum, int64_t grade_raw, const ecu_cal_t *cal)
{
    int64_t w = clamp(wheel_sum, 0, 131070);
    int64_t aero = mul_shift_round(w * w, cal->aero_q40, 40);
    int64_t grade = mul_shift_round(grade_raw, cal->grade_q8, 8);
    return sat_s32((int64_t)cal->rolling_torque_cnm + aero + grade);
}

static int64_t desired_accel(int64_t tf_cnm, int64_t load_cnm, const ecu_gear_cal_t *g)
{
    int64_t u = mul_shift_round(tf_cnm, g->gf_q16, 16) - mul_shift_round(load_cnm, g->gt_q16, 16);
    return clamp(u, -ACCEL_LIMIT, ACCEL_LIMIT);
}

/* ---- modes.py ---- */

static int64_t update_debounce(int64_t count, int64_t pedal_delta, const ecu_cal_t *cal)
{
    int64_t th = cal->pedal_rate_threshold_raw;
    if (pedal_delta >= th) {
        return (count > 0) ? count + 1 : 1;
    }
    if (pedal_delta <= -th) {
        return (count < 0) ? count - 1 : -1;
    }
    return 0;
}

static int32_t classify_event(int64_t count, int64_t pre_event_accel, const ecu_cal_t *cal)
{
    if (count >= cal->debounce_steps) {
        return (pre_event_accel > cal->backlash_accel_threshold) ? ECU_MODE_TIP_IN
                                                                 : ECU_MODE_TIP_IN_BACKLASH;
    }
    int64_t tip_out_windows = (cal->tip_out_debounce_steps > 0) ? cal->tip_out_debounce_steps
                                                                : cal->debounce_steps;
    if (count <= -tip_out_windows) {
        return ECU_MODE_TIP_OUT;
    }
    return ECU_MODE_IDLE;
}

/* ---- controller.py ---- */

static int64_t gain(int32_t mode, int64_t steps_since_event, const ecu_cal_t *cal,
                    int64_t scale_q8)
{
    int64_t k;
    if (cal->schedule == SCHEDULE_PAPER &&
        (mode == ECU_MODE_TIP_IN || mode == ECU_MODE_TIP_IN_BACKLASH)) {
        int64_t k0;
        int64_t knee;
        int64_t slope_q8;
        int64_t t;
        if (mode == ECU_MODE_TIP_IN) {
            k0 = cal->sched_nobl_k0;
            knee = cal->sched_nobl_steps;
            slope_q8 = cal->sched_nobl_slope_q8;
        } else {
            k0 = cal->sched_bl_k0;
            knee = cal->sched_bl_steps;
            slope_q8 = cal->sched_bl_slope_q8;
        }
        t = clamp(steps_since_event, 0, 1000000);
        k = (t <= knee) ? k0 : k0 + mul_shift_round(t - knee, slope_q8, 8);
    } else if (mode == ECU_MODE_TIP_IN) {
        k = cal->gain_tip_in;
    } else if (mode == ECU_MODE_TIP_IN_BACKLASH) {
        k = cal->gain_backlash;
    } else if (mode == ECU_MODE_TIP_OUT) {
        k = cal->gain_tip_out;
    } else {
        k = 0;
    }
    return mul_shift_round(clamp(k, 0, cal->gain_max), clamp(scale_q8, 0, 4096), 8);
}

static int64_t torque_from_integrator(int64_t integ, int64_t k, const ecu_cal_t *cal)
{
    if (cal->gain_form == FORM_GAIN_AFTER) {
        return clamp(integ * k, 0, TC_MAX_UNM);
    }
    return clamp(integ, 0, TC_MAX_UNM);
}

static int64_t integrate(int64_t integ, int64_t error, int64_t k, bool saturated_high,
                         bool saturated_low, const ecu_cal_t *cal)
{
    if ((saturated_high && error > 0) || (saturated_low && error < 0)) {
        return integ;
    }
    if (cal->gain_form == FORM_GAIN_AFTER) {
        int64_t next = integ + mul_shift_round(error, cal->dt_q8, 8);
        return clamp(next, -INTEG_AFTER_LIMIT, INTEG_AFTER_LIMIT);
    }
    return clamp(sat_s32(integ + mul_shift_round(error * k, cal->dt_q8, 8)), -TC_MAX_UNM,
                 TC_MAX_UNM);
}

/* the largest I with K*I <= Tc (after form), by bisection: no divide */
static int64_t integrator_for(int64_t tc_unm, int64_t k, const ecu_cal_t *cal)
{
    int64_t lo = 0;
    int64_t hi = INTEG_AFTER_LIMIT;
    if (cal->gain_form != FORM_GAIN_AFTER) {
        return tc_unm;
    }
    if (k <= 0) {
        return 0;
    }
    while (lo < hi) {
        int64_t mid = (lo + hi + 1) / 2; /* non-negative: the same as Python's >> 1 */
        if (mid * k <= tc_unm) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    return lo;
}

static int64_t clamp_command(int64_t tc_unm, const ecu_cal_t *cal)
{
    return clamp(mul_shift_round(tc_unm, cal->clamp_per_unm_q32, 32), 0, cal->clamp_max_raw);
}

/* controller.control_steps_for: fewer periods of control after a large tip-in */
static int64_t control_steps_for(int64_t event_mode, int64_t torque_step_cnm, const ecu_cal_t *cal,
                                 const ecu_gear_cal_t *g)
{
    int64_t steps = cal->control_steps;
    if ((event_mode != ECU_MODE_TIP_OUT) && (cal->close_plan_steps > 0)) {
        steps = cal->close_start_steps; /* the planned closing starts after the first peak */
    } else if ((cal->control_cnm_per_step > 0) && (event_mode != ECU_MODE_TIP_OUT)) {
        int64_t factor = (g != NULL) ? g->control_cut_q8 : 256;
        int64_t excess = clamp(torque_step_cnm - cal->control_knee_cnm, 0, 16777216);
        int64_t most = mul_shift_round(clamp(cal->control_steps - cal->control_min_steps, 0,
                                             1048576), factor, 8);
        int64_t cut = (excess * factor) / ((int64_t)cal->control_cnm_per_step * 256);
        steps = cal->control_steps - clamp(cut, 0, clamp(most, 0, cal->control_steps));
    } else {
        /* a tip-out, or a calibration without the cut: the whole control phase */
    }
    return steps;
}

static int64_t reengage_accel_offset(int64_t previous, int64_t slip_raw, bool escalate,
                                     const ecu_cal_t *cal)
{
    int64_t rate = cal->reengage_du_rate;
    int64_t target;
    if (escalate) {
        return clamp(previous + rate, 0, 32767);
    }
    target = (abs64(slip_raw) > cal->reengage_slip_low_raw) ? cal->reengage_du_max
                                                            : cal->reengage_du_min;
    return clamp(target, previous - rate, previous + rate);
}

static int64_t locked_torque(int64_t tf_cnm, int64_t accel, const ecu_gear_cal_t *g)
{
    return sat_s32(tf_cnm * 10000 - mul_shift_round(accel, g->ifn_q8, 8));
}

static int64_t feedforward_torque(int64_t tf_cnm, int64_t u, int64_t du, const ecu_gear_cal_t *g)
{
    return clamp(sat_s32(locked_torque(tf_cnm, u, g) + mul_shift_round(du, g->jwn_q8, 8)), 0,
                 TC_MAX_UNM);
}

static int64_t corrected_torque(int64_t feedforward_unm, int64_t integ, int64_t k,
                                const ecu_cal_t *cal)
{
    int64_t correction = (cal->gain_form == FORM_GAIN_AFTER) ? integ * k : integ;
    return clamp(feedforward_unm + correction, 0, TC_MAX_UNM);
}

static int64_t idle_clamp(int64_t tf_cnm, int64_t y, const ecu_gear_cal_t *g,
                          const ecu_cal_t *cal)
{
    int64_t carried;
    int64_t scaled;
    int64_t torque;
    if (cal->idle_margin_q8 <= 0 || g == NULL) {
        return cal->clamp_max_raw;
    }
    carried = abs64(locked_torque(tf_cnm, y, g));
    scaled = mul_shift_round(carried, cal->idle_margin_q8, 8);
    torque = scaled + cal->idle_offset_unm;
    if (cal->idle_form == IDLE_LARGER) { /* the larger of margin x carried + 2 N m, + offset */
        int64_t with_floor = scaled + IDLE_FLOOR_UNM;
        int64_t with_offset = carried + cal->idle_offset_unm;
        torque = (with_floor > with_offset) ? with_floor : with_offset;
    }
    return clamp_command(clamp(torque, 0, TC_MAX_UNM), cal);
}

/* reengage_steps < 0: before the re-engagement (Python's None) */
static int64_t slip_error(int64_t slip_raw, int64_t reengage_steps, const ecu_cal_t *cal,
                          const ecu_gear_cal_t *g)
{
    int64_t target = mul_shift_round(cal->slip_target_raw, (g != NULL) ? g->slip_target_q8 : 256,
                                     8);
    if (reengage_steps >= 0) {
        int64_t rate = mul_shift_round(cal->slip_release_q16,
                                       (g != NULL) ? g->slip_release_q8 : 256, 8);
        int64_t left = clamp(65536 - (reengage_steps * rate), 0, 65536);
        target = mul_shift_round(target, left, 16);
    }
    return clamp(abs64(slip_raw) - target, -32767, 32767);
}

static int64_t slip_torque(int64_t slip_raw, int64_t reengage_steps, const ecu_cal_t *cal,
                           const ecu_gear_cal_t *g)
{
    return sat_s32(slip_error(slip_raw, reengage_steps, cal, g) * cal->slip_kp_unm);
}

/* the push's limit is slip_push_ahead_q8 (if not 0) in a tip-in ahead of its target, with an
 * actuator not known to be slow */
static int64_t slip_push(int64_t slip_torque_unm, int64_t feedforward_unm, const ecu_cal_t *cal,
                         bool ahead)
{
    int64_t share = (ahead && (cal->slip_push_ahead_q8 > 0)) ? cal->slip_push_ahead_q8
                                                              : cal->slip_push_max_q8;
    if ((share <= 0) || (slip_torque_unm <= 0)) {
        return slip_torque_unm;
    }
    int64_t limit = mul_shift_round((feedforward_unm > 0) ? feedforward_unm : 0, share, 8);
    return (slip_torque_unm < limit) ? slip_torque_unm : limit;
}

static int64_t servo_command(int64_t target_raw, int64_t actual_raw, const ecu_cal_t *cal)
{
    int64_t error = clamp(target_raw, 0, 65535) - clamp(actual_raw, 0, 65535);
    return clamp(target_raw + mul_shift_round(error, cal->actuator_kf_q8, 8), 0,
                 cal->clamp_max_raw);
}

#define RESPONSE_SUM_MAX 16777216 /* 2^24: the response sums are halved together above it */

/* The actuator's response sums after one more period of an event (controller.py's
 * actuator_response): the measured force's move, and the error that drove it. */
static void actuator_response(ecu_state_t *w, int64_t actual_raw)
{
    if (w->clamp_seen_raw >= 0) {
        int64_t actual = clamp(actual_raw, 0, 65535);
        int64_t moved = (int64_t)w->clamp_moved_raw + abs64(actual - w->clamp_seen_raw);
        int64_t lag = (int64_t)w->clamp_lag_raw +
                      abs64(clamp(w->clamp_sent_raw, 0, 65535) - w->clamp_seen_raw);
        if (moved > RESPONSE_SUM_MAX || lag > RESPONSE_SUM_MAX) {
            moved = moved / 2;
            lag = lag / 2;
        }
        w->clamp_moved_raw = narrow(moved);
        w->clamp_lag_raw = narrow(lag);
    }
}

/* The servo may act: enough movement seen, and less than the gate's fraction per period. */
static bool servo_engaged(const ecu_state_t *w, const ecu_cal_t *cal)
{
    return (cal->actuator_kf_q8 > 0) && (w->clamp_moved_raw >= cal->servo_evidence_raw) &&
           (((int64_t)w->clamp_moved_raw * 256) < ((int64_t)w->clamp_lag_raw * cal->servo_gate_q8));
}

/* controller.actuator_quick: known to follow more than close_quick_q8 of its error */
static bool actuator_quick(const ecu_state_t *w, const ecu_cal_t *cal)
{
    return (cal->close_quick_q8 > 0) && (w->clamp_moved_raw >= cal->servo_evidence_raw) &&
           (((int64_t)w->clamp_moved_raw * 256) > ((int64_t)w->clamp_lag_raw * cal->close_quick_q8));
}

/* planned_closing.actuator_slow: known to follow less than close_slow_q8 of its error */
static bool actuator_slow(const ecu_state_t *w, const ecu_cal_t *cal)
{
    return (cal->close_slow_q8 > 0) && (w->clamp_moved_raw >= cal->servo_evidence_raw) &&
           (((int64_t)w->clamp_moved_raw * 256) < ((int64_t)w->clamp_lag_raw * cal->close_slow_q8));
}

/* planned_closing.slow_share_q8: how much of the slow actuator's longer plan (Q8), graded
 * from none at close_slow_from_q8 of its error per period to all at actuator_slow */
static int64_t slow_share_q8(const ecu_state_t *w, const ecu_cal_t *cal)
{
    int64_t span = (int64_t)cal->close_slow_from_q8 - cal->close_slow_q8;
    int64_t moved = w->clamp_moved_raw;
    int64_t lag = w->clamp_lag_raw;
    int64_t share = 0;
    if (actuator_slow(w, cal)) {
        share = 256;
    } else if ((cal->close_slow_q8 > 0) && (span > 0) && (moved >= cal->servo_evidence_raw) &&
               (lag > 0)) {
        share = clamp((((lag * cal->close_slow_from_q8) - (moved * 256)) * 256) / (lag * span),
                      0, 256);
    } else {
        share = 0;
    }
    return share;
}

static bool is_measured(const ecu_inputs_t *x)
{
    return x->actuator_ok && (x->actuator_status_raw == 0);
}

/* reengage_steps < 0: in control */
static bool closing_too_fast(int64_t slip_prev_raw, int64_t slip_raw, int64_t reengage_steps,
                             const ecu_cal_t *cal)
{
    int64_t limit;
    if (reengage_steps < 0) {
        limit = cal->close_rate_control_raw;
    } else if (cal->close_rate_reengage_raw <= 0) {
        limit = 0;
    } else {
        limit = (int64_t)cal->close_rate_reengage_raw +
                mul_shift_round(clamp(reengage_steps, 0, 1048576), cal->close_rate_rise_q8, 8);
    }
    return (limit > 0) && ((abs64(slip_prev_raw) - abs64(slip_raw)) > limit);
}

/* ecu/friction.py: the clutch's friction learnt from the engine's side */
static int64_t carried_torque(int64_t tf_sum_cnm, int64_t speed_raw, int64_t speed_prev_raw,
                              const ecu_cal_t *cal)
{
    int64_t dw = clamp(speed_raw, 0, 65535) - clamp(speed_prev_raw, 0, 65535);
    return sat_s32((tf_sum_cnm * 5000) - (dw * cal->friction_if_unm));
}

static int64_t friction_scale(int64_t scale_q12, int64_t carried_unm, int64_t clamp_raw,
                              int64_t slip_prev_raw, int64_t slip_raw, const ecu_cal_t *cal)
{
    if ((cal->friction_rate_q8 <= 0) || (clamp_raw <= 0) ||
        (abs64(carried_unm) < ECU_FRICTION_TORQUE_MIN_UNM)) {
        return scale_q12;
    }
    int64_t needed = clamp(mul_shift_round(abs64(carried_unm), cal->clamp_per_unm_q32, 32), 0,
                           1048576);
    int64_t kinetic_q12 = 4096 + mul_shift_round(clamp(abs64(slip_prev_raw), 0, 32767),
                                                 cal->friction_stribeck_q16, 16);
    needed = mul_shift_round(needed, kinetic_q12, 12);
    /* the period's estimate of the factor: the measured clamp over the one the torque needs */
    int64_t estimate = clamp((clamp_raw * 4096) / ((needed > 0) ? needed : 1),
                             ECU_FRICTION_SCALE_MIN_Q12, ECU_FRICTION_SCALE_MAX_Q12);
    int64_t low = cal->friction_slip_min_raw;
    int64_t band = cal->lock_slip_raw;
    bool slipping = ((slip_prev_raw >= low) && (slip_raw >= low) && (carried_unm > 0)) ||
                    ((slip_prev_raw <= -low) && (slip_raw <= -low) && (carried_unm < 0));
    bool stuck = (-band <= slip_prev_raw) && (slip_prev_raw <= band) && (-band <= slip_raw) &&
                 (slip_raw <= band);
    if (!(slipping || (stuck && (estimate < scale_q12)))) {
        return scale_q12;
    }
    return clamp(scale_q12 + mul_shift_round(estimate - scale_q12, cal->friction_rate_q8, 8),
                 ECU_FRICTION_SCALE_MIN_Q12, ECU_FRICTION_SCALE_MAX_Q12);
}

/* the factor an event's clamp uses: the learnt one once the clutch slipped in it, before
 * that friction_hedge_q12 of it (none without a learner) */
static int64_t hedged(int64_t scale_q12, bool slipped, const ecu_cal_t *cal)
{
    int64_t scale = scale_q12;
    if (!slipped && (cal->friction_rate_q8 > 0)) {
        scale = clamp(mul_shift_round(scale_q12, cal->friction_hedge_q12, 12),
                      ECU_FRICTION_SCALE_MIN_Q12, ECU_FRICTION_SCALE_MAX_Q12);
    }
    return scale;
}

/* friction.applied_scale: the learnt factor less friction_deadband_q12 towards 1 */
static int64_t applied_scale(int64_t scale_q12, const ecu_cal_t *cal)
{
    int64_t band = cal->friction_deadband_q12;
    int64_t one = ECU_FRICTION_SCALE_ONE_Q12;
    int64_t applied = one;
    if (scale_q12 > (one + band)) {
        applied = scale_q12 - band;
    } else if (scale_q12 < (one - band)) {
        applied = scale_q12 + band;
    } else {
        applied = one;
    }
    return applied;
}

/* friction.scaled_clamp: a clamp request for the calibrated mu, for the applied factor */
static int64_t scaled_clamp(int64_t clamp_raw, int64_t scale_q12, const ecu_cal_t *cal)
{
    return clamp(mul_shift_round(clamp_raw, applied_scale(scale_q12, cal), 12), 0,
                 cal->clamp_max_raw);
}

/* controller.slip_scaled: a slip term times the gear's slip_scale_q8 (1.0 without a gear) */
static int64_t slip_scaled(int64_t value, const ecu_gear_cal_t *g)
{
    return mul_shift_round(value, (g != NULL) ? g->slip_scale_q8 : 256, 8);
}

static int64_t slip_closing(int64_t slip_raw, int64_t reengage_steps, const ecu_gear_cal_t *g,
                            const ecu_cal_t *cal)
{
    return slip_scaled(slip_error(slip_raw, reengage_steps, cal, g), g);
}

/* planned_closing.rise_steps: the planned rate's rise, close_up_steps times the gear's
 * close_up_q8 */
static int64_t rise_steps(const ecu_gear_cal_t *gear, const ecu_cal_t *cal)
{
    return (gear != NULL) ? mul_shift_round(cal->close_up_steps, gear->close_up_q8, 8)
                          : (int64_t)cal->close_up_steps;
}

/* controller.closing_plan: the planned slip magnitude (slip LSB) and its fall (LSB per
 * period, Q8) steps into the re-engagement; every operand is non-negative, so / is floor */
static void closing_plan(int64_t steps, int64_t from_raw, int64_t plan_steps,
                         const ecu_gear_cal_t *gear, const ecu_cal_t *cal, int64_t *planned,
                         int64_t *rate)
{
    int64_t n = clamp(plan_steps, 1, 1048576);
    int64_t land = clamp(cal->close_land_steps, 0, n);
    int64_t up = clamp(rise_steps(gear, cal), 0, n - land);
    int64_t start = clamp(from_raw, 0, 32767);
    int64_t rate_q8 = (start * 512) / ((2 * n) - land - up);
    *planned = 0;
    *rate = 0;
    if ((steps >= 0) && (steps < n)) {
        if (steps < up) {
            *planned = clamp(start - (((rate_q8 * steps * steps) / (2 * up)) / 256), 0, start);
            *rate = (rate_q8 * steps) / up;
        } else if (steps <= (n - land)) {
            *planned = clamp(start - (((rate_q8 * ((2 * steps) - up)) / 2) / 256), 0, start);
            *rate = rate_q8;
        } else {
            int64_t left = n - steps;
            *planned = clamp(((rate_q8 * left * left) / (2 * land)) / 256, 0, start);
            *rate = (rate_q8 * left) / land;
        }
    }
}

/* ---- core.py ---- */

typedef struct {
    bool inputs_ok;
    const ecu_gear_cal_t *gear; /* NULL: none, or invalid */
    int64_t y;
    int64_t y_pre;
    int64_t tf_cnm;
    int64_t u;
    int64_t slip;
    int64_t lock_count;
    int64_t debounce;
    int64_t filled;
    int64_t good;
} signals_t;

static const ecu_gear_cal_t *cal_gear(const ecu_cal_t *cal, int32_t gear_raw)
{
    int32_t i;
    for (i = 0; i < cal->n_gears && i < ECU_GEARS_MAX; i++) {
        if (cal->gears[i].gear == gear_raw) {
            return &cal->gears[i];
        }
    }
    return NULL;
}

static void push(int32_t *hist, int32_t n, int32_t value)
{
    int32_t i;
    for (i = 0; i + 1 < n; i++) {
        hist[i] = hist[i + 1];
    }
    hist[n - 1] = value;
}

static int64_t scale_of(const ecu_gear_cal_t *g)
{
    return (g != NULL) ? g->gain_scale_q8 : 256;
}

static bool is_control_mode(int32_t mode)
{
    return mode == ECU_MODE_TIP_IN || mode == ECU_MODE_TIP_IN_BACKLASH ||
           mode == ECU_MODE_TIP_OUT;
}

/* an event: its control or its re-engagement (where the servo acts and the lag is learnt) */
static bool is_event_mode(int32_t mode)
{
    return is_control_mode(mode) || (mode == ECU_MODE_REENGAGE);
}

/* the clamp request for a torque capacity, at the friction learnt (hedged until the clutch
 * slips in the event) */
static int64_t clamp_for(int64_t tc_unm, const ecu_state_t *w, const ecu_cal_t *cal)
{
    return scaled_clamp(clamp_command(tc_unm, cal),
                        hedged(w->friction_scale_q12, w->event_slipped, cal), cal);
}

/* reads the inputs and pushes them onto the histories of *w */
static void read_signals(ecu_state_t *w, const ecu_inputs_t *x, const ecu_cal_t *cal,
                         signals_t *s)
{
    int64_t wheel_sum;
    int64_t tt_cnm;
    int64_t grade;
    int32_t win = cal->accel_window_steps;
    int32_t nw = w->n_wheel;
    bool locked;
    s->inputs_ok = x->pedal_ok && x->engine_ok && x->wheels_ok && x->trans_ok;
    s->gear = x->trans_ok ? cal_gear(cal, x->gear_raw) : NULL;
    wheel_sum = clamp(x->wheel_fl_raw, 0, 65535) + clamp(x->wheel_fr_raw, 0, 65535);
    push(w->wheel_hist, nw, x->wheels_ok ? (int32_t)wheel_sum : w->wheel_hist[nw - 1]);
    push(w->pedal_hist, w->n_pedal,
         x->pedal_ok ? (int32_t)clamp(x->pedal_raw, 0, 255) : w->pedal_hist[w->n_pedal - 1]);
    s->tf_cnm = (clamp(x->engine_torque_raw, 0, 4095) - TORQUE_OFFSET_RAW) * 10;
    push(w->torque_hist, w->n_torque,
         x->engine_ok ? (int32_t)s->tf_cnm : w->torque_hist[w->n_torque - 1]);
    grade = x->grade_ok ? clamp(x->grade_raw, -32767, 32767) : 0;
    tt_cnm = load_torque_cnm(w->wheel_hist[nw - 1], grade, cal);
    s->slip = clamp(clamp(x->engine_speed_raw, 0, 65535) - clamp(x->trans_speed_raw, 0, 65535),
                    -SLIP_LIMIT, SLIP_LIMIT);
    locked = (-(int64_t)cal->lock_slip_raw <= s->slip) && (s->slip <= cal->lock_slip_raw);
    s->y = measured_accel(w->wheel_hist[nw - 1], w->wheel_hist[nw - 1 - win], cal);
    s->y_pre = measured_accel(w->wheel_hist[win], w->wheel_hist[0], cal);
    s->u = (s->gear != NULL) ? desired_accel(s->tf_cnm, tt_cnm, s->gear) : 0;
    s->lock_count = locked ? clamp((int64_t)w->lock_count + 1, 0, 255) : 0;
    s->debounce = update_debounce(w->debounce,
                                  (int64_t)w->pedal_hist[w->n_pedal - 1] - w->pedal_hist[0], cal);
    s->filled = clamp((int64_t)w->filled + (s->inputs_ok ? 1 : 0), 0, 65536);
    s->good = s->inputs_ok ? clamp((int64_t)w->good_count + 1, 0, 65536) : 0;
}

/* core.py _learn_friction: last period's evidence on the clutch's friction, in events only;
 * the first slip of an event hands the hedged factor to the learner */
static void learn_friction(ecu_state_t *w, const signals_t *s, const ecu_inputs_t *x,
                           const ecu_cal_t *cal)
{
    if (is_event_mode(w->mode) && !w->event_slipped &&
        (abs64(s->slip) >= cal->friction_slip_min_raw)) {
        w->event_slipped = true;
        w->friction_scale_q12 = narrow(hedged(w->friction_scale_q12, false, cal));
    }
    if (!is_event_mode(w->mode) || (w->clamp_seen_raw < 0) || (w->speed_prev_raw < 0) ||
        !(x->engine_ok && is_measured(x))) {
        return;
    }
    int64_t carried = carried_torque((int64_t)w->tf_prev_cnm + s->tf_cnm, x->engine_speed_raw,
                                     w->speed_prev_raw, cal);
    int64_t mean_clamp = mul_shift_round((int64_t)w->clamp_seen_raw +
                                         clamp(x->clamp_actual_raw, 0, 65535), 1, 1);
    w->friction_scale_q12 = narrow(friction_scale(w->friction_scale_q12, carried, mean_clamp,
                                                  w->slip_prev_raw, s->slip, cal));
}

static int32_t ramp_up(int32_t clamp_raw, const ecu_cal_t *cal)
{
    return narrow(clamp((int64_t)clamp_raw + cal->clamp_ramp_raw, 0, cal->clamp_max_raw));
}

static void enter_fault(ecu_state_t *w, const ecu_cal_t *cal)
{
    if (w->mode != ECU_MODE_FAULT) {
        w->mode = ECU_MODE_FAULT;
        w->steps = 0;
    }
    w->gain = 0;
    w->integ = 0;
    w->tc_unm = 0;
    w->reengage_du = 0;
    w->ramping = false;
    w->feedforward = false;
    w->clamp_raw = ramp_up(w->clamp_raw, cal);
}

static void mode_init(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal)
{
    w->clamp_raw = cal->clamp_max_raw;
    if (s->inputs_ok && s->filled >= w->n_wheel) {
        w->mode = ECU_MODE_IDLE;
        w->steps = 0;
    }
}

static void mode_fault(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal)
{
    w->clamp_raw = ramp_up(w->clamp_raw, cal);
    if (s->good >= cal->recover_steps && w->clamp_raw == cal->clamp_max_raw) {
        w->mode = ECU_MODE_IDLE;
        w->steps = 0;
    }
}

static bool torque_follows(int32_t event, const ecu_state_t *w, const ecu_cal_t *cal)
{
    int64_t change = (int64_t)w->torque_hist[w->n_torque - 1] - w->torque_hist[0];
    return (event == ECU_MODE_TIP_OUT) ? (change <= -(int64_t)cal->torque_follow_cnm)
                                       : (change >= cal->torque_follow_cnm);
}

static int64_t tip_out_feedforward(int64_t tf_cnm, int64_t u, const ecu_gear_cal_t *g,
                                   const ecu_cal_t *cal)
{
    return clamp(mul_shift_round(locked_torque(tf_cnm, u, g), cal->tip_out_margin_q8, 8), 0,
                 TC_MAX_UNM);
}

static void start_event(ecu_state_t *w, int32_t event, int64_t k)
{
    w->mode = event;
    w->steps = 0;
    w->event_mode = event;
    w->event_steps = 0;
    w->gain = narrow(k);
    w->event_tf_cnm = w->torque_hist[0]; /* the step the control phase is cut for */
    w->event_slipped = false;             /* the friction hedged until it slips */
}

static void mode_idle(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal)
{
    const ecu_gear_cal_t *g = s->gear;
    int32_t event;
    int64_t k;
    int64_t tc;
    int64_t integ;
    w->clamp_raw = narrow(scaled_clamp(idle_clamp(s->tf_cnm, s->y, g, cal), w->friction_scale_q12, cal));
    event = classify_event(s->debounce, s->y_pre, cal);
    if (event == ECU_MODE_IDLE || g == NULL) {
        return;
    }
    if (!torque_follows(event, w, cal)) {
        if (abs64(s->debounce) == cal->debounce_steps) { /* counted once per pedal event */
            w->implausible = narrow(clamp((int64_t)w->implausible + 1, 0, 255));
        }
        return;
    }
    k = gain(event, 0, cal, g->gain_scale_q8);
    if (cal->law == LAW_FEEDFORWARD) {
        int64_t start = (event == ECU_MODE_TIP_OUT)
                            ? mul_shift_round(cal->ff_start_tip_out_q8, g->tip_out_start_q8, 8)
                            : cal->ff_start_q8;
        tc = clamp(mul_shift_round(locked_torque(s->tf_cnm, s->y, g), start, 8), 0, TC_MAX_UNM);
        start_event(w, event, k);
        w->feedforward = false;
        w->integ = 0;
        w->tc_unm = narrow(tc);
        w->ff_start_unm = narrow(tc);
        w->clamp_raw = narrow(clamp_for(tc, w, cal));
        return;
    }
    if (event == ECU_MODE_TIP_OUT) {
        tc = tip_out_feedforward(s->tf_cnm, s->u, g, cal);
    } else {
        tc = clamp(locked_torque(s->tf_cnm, s->y, g), 0, TC_MAX_UNM); /* bumpless */
    }
    integ = integrator_for(tc, k, cal);
    tc = torque_from_integrator(integ, k, cal);
    start_event(w, event, k);
    w->feedforward = (event == ECU_MODE_TIP_OUT);
    w->integ = narrow(integ);
    w->tc_unm = narrow(tc);
    w->clamp_raw = narrow(clamp_for(tc, w, cal));
}

/* controller.lock_confirmed: the slip counts as locked, so the clamp may ramp to idle
   (late: a planned closing past its plan) */
static bool lock_confirmed(const signals_t *s, const ecu_cal_t *cal, bool late)
{
    bool confirmed = s->lock_count >= cal->lock_confirm_steps;
    if (confirmed && (cal->lock_settle_steps > 0) && !late) {
        confirmed = (abs64(s->slip) <= cal->lock_exact_raw) ||
                    (s->lock_count >= cal->lock_settle_steps);
    }
    return confirmed;
}

/* the feed-forward ramp's rate (controller.py's feedforward_ramp_q16) */
static int64_t ramp_q16(const ecu_state_t *w, const ecu_cal_t *cal, const ecu_gear_cal_t *g)
{
    int64_t rate = cal->ff_ramp_q16;
    if (w->event_mode == ECU_MODE_TIP_OUT) {
        int64_t factor = (g != NULL) ? g->tip_out_ramp_q8 : 256;
        rate = mul_shift_round(cal->ff_ramp_tip_out_q16, factor, 8);
        rate = (rate > 1) ? rate : 1;
    }
    return rate;
}

static int64_t feedforward_now(const ecu_state_t *w, const signals_t *s, int64_t du,
                               const ecu_cal_t *cal)
{
    int64_t target;
    int64_t frac;
    int64_t now;
    if (s->gear == NULL) {
        return 0;
    }
    target = feedforward_torque(s->tf_cnm, s->u, du, s->gear);
    if ((cal->ff_rise_unm > 0) && (w->event_mode != ECU_MODE_TIP_OUT)) {
        /* a tip-in's rise (controller.py's feedforward_along): at most ff_rise_unm a period */
        int64_t risen = (int64_t)w->ff_start_unm + ((int64_t)cal->ff_rise_unm * w->event_steps);
        now = (target < risen) ? target : risen;
    } else {
        frac = clamp((int64_t)w->event_steps * ramp_q16(w, cal, s->gear), 0, 65536);
        now = (int64_t)w->ff_start_unm + mul_shift_round(target - w->ff_start_unm, frac, 16);
    }
    return now;
}

static void mode_control(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal)
{
    int64_t k = gain(w->mode, w->steps, cal, scale_of(s->gear));
    bool feedforward = w->feedforward;
    bool sat_high = w->clamp_raw >= cal->clamp_max_raw;
    bool sat_low = w->tc_unm <= 0;
    int64_t integ;
    int64_t tc = 0;
    if (cal->law == LAW_FEEDFORWARD) { /* the correction waits for the ramp and the window */
        bool settled =
            ((int64_t)w->event_steps - cal->accel_window_steps) * ramp_q16(w, cal, s->gear) >=
            65536;
        integ = integrate(w->integ, settled ? s->u - s->y : 0, k,
                          sat_high || closing_too_fast(w->slip_prev_raw, s->slip, -1, cal),
                          sat_low, cal);
        int64_t ff = feedforward_now(w, s, 0, cal);
        int64_t push = slip_push(slip_torque(s->slip, -1, cal, s->gear), ff, cal,
                                 (w->event_mode != ECU_MODE_TIP_OUT) && (s->y > s->u) &&
                                     !servo_engaged(w, cal));
        tc = corrected_torque(ff + push, integ, k, cal);
    } else if (feedforward && (s->tf_cnm - w->tf_prev_cnm < -(int64_t)cal->torque_settled_cnm ||
                               w->steps <= cal->debounce_steps)) {
        tc = (s->gear != NULL) ? tip_out_feedforward(s->tf_cnm, s->u, s->gear, cal) : 0;
        integ = integrator_for(tc, k, cal);
    } else {
        feedforward = false;
        integ = integrate(w->integ, s->u - s->y, k, sat_high, sat_low, cal);
    }
    if (cal->law != LAW_FEEDFORWARD) {
        tc = torque_from_integrator(integ, k, cal);
    }
    w->gain = narrow(k);
    w->integ = narrow(integ);
    w->tc_unm = narrow(tc);
    w->clamp_raw = narrow(clamp_for(tc, w, cal));
    w->feedforward = feedforward;
    if (w->steps >= control_steps_for(w->event_mode, s->tf_cnm - w->event_tf_cnm, cal, s->gear)) {
        w->mode = ECU_MODE_REENGAGE;
        w->steps = 0;
        w->reengage_du = 0;
        w->close_from_raw = narrow(clamp(abs64(s->slip), 0, 32767));
        w->close_p_unm = 0;
        w->ramping = lock_confirmed(s, cal, false);
    }
}

/* core._reengage and core._planned: the state after a period that closes the slip */
static void store_closing(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal, int64_t k,
                          int64_t du, int64_t integ, int64_t tc, bool late)
{
    int64_t clamp_raw = clamp_for(tc, w, cal);
    w->gain = narrow(k);
    w->reengage_du = narrow(du);
    w->integ = narrow(integ);
    w->tc_unm = narrow(tc);
    w->clamp_raw = narrow(clamp_raw);
    w->ramping = lock_confirmed(s, cal, late) || (clamp_raw >= cal->clamp_max_raw);
}

/* planned_closing.quick_lag_q8: the P-term's lag behind an actuator quicker than the nominal
 * one, the share of the way per period (Q8; 256: none): 1/a = 1/c + 1 - 1/r */
static int64_t quick_lag_q8(const ecu_state_t *w, const ecu_cal_t *cal)
{
    int64_t c = cal->close_quick_lag_q8;
    int64_t moved = w->clamp_moved_raw;
    int64_t lag = w->clamp_lag_raw;
    int64_t share = 256;
    if ((c > 0) && (moved >= cal->servo_evidence_raw) && ((moved * 256) > (lag * c))) {
        share = clamp((256 * c * moved) / ((moved * (256 + c)) - (c * lag)), 1, 256);
    }
    return share;
}

/* planned_closing.behind_torque_unm: the torque on how far the slip is behind the plan, through
 * the lag quick_lag_q8 from last period's */
static int64_t behind_torque(int64_t prev_unm, int64_t behind, const ecu_state_t *w,
                             const ecu_cal_t *cal)
{
    int64_t kp = actuator_quick(w, cal) ? cal->close_kp_quick_unm : cal->close_kp_unm;
    int64_t target = clamp(behind * kp, -TC_MAX_UNM, TC_MAX_UNM);
    int64_t share = quick_lag_q8(w, cal);
    return (share >= 256) ? target : (prev_unm + mul_shift_round(target - prev_unm, share, 8));
}

/* planned_closing.planned_excess_unm: the torque above the locked one that closes the slip at
 * rate_q8, If times the rate times the gear's J / If */
static int64_t planned_excess(int64_t rate_q8, const ecu_gear_cal_t *gear, const ecu_cal_t *cal)
{
    int64_t excess = mul_shift_round(rate_q8, cal->friction_if_unm, 8);
    return (gear != NULL) ? mul_shift_round(excess, gear->close_j_q8, 8) : excess;
}

/* planned_closing._plan_within: the plan whose constant rate's excess is share_q12 of the step
 * (0 with no share; the longest with no rate) */
static int64_t plan_within(int64_t share_q12, int64_t from_raw, int64_t step_unm,
                           const ecu_gear_cal_t *gear, const ecu_cal_t *cal)
{
    int64_t least = rise_steps(gear, cal) + cal->close_land_steps;
    int64_t result = 0;
    if (share_q12 > 0) {
        int64_t cap_unm = mul_shift_round(clamp(step_unm, 0, 2147483648LL), share_q12, 12);
        int64_t j_q8 = (gear != NULL) ? gear->close_j_q8 : 256;
        int64_t per_rate = (int64_t)cal->friction_if_unm * j_q8;
        int64_t rate_cap_q8 = (cap_unm * 65536) / ((per_rate > 1) ? per_rate : 1);
        if (rate_cap_q8 <= 0) {
            result = 1048576; /* 2 ** 20 periods: past any longest plan */
        } else {
            result = (((clamp(from_raw, 0, 32767) * 512) / rate_cap_q8) + least + 1) / 2;
        }
    }
    return result;
}

/* planned_closing.plan_steps_for: the plan's length; longer behind a slow actuator
 * (actuator_slow: its excess at most close_slow_excess_q12 of the engine torque's step) and,
 * by the learnt factor's share of close_weak_span_q12, on a clutch found weak (on the way to
 * close_weak_excess_q12); to close_plan_slow_steps after the event at most */
static int64_t plan_steps_for(int64_t entry, int64_t slow_q8, int64_t friction_q12,
                              int64_t from_raw, int64_t step_unm, const ecu_gear_cal_t *gear,
                              const ecu_cal_t *cal)
{
    int64_t least = rise_steps(gear, cal) + cal->close_land_steps;
    int64_t plan = (int64_t)cal->close_plan_steps - entry;
    int64_t longest = (int64_t)cal->close_plan_slow_steps - entry;
    int64_t result;
    plan = (plan > least) ? plan : least;
    if ((step_unm <= 0) || (longest <= plan)) {
        result = plan;
    } else {
        int64_t slow_plan = plan;
        if (slow_q8 > 0) {
            int64_t slow_within = clamp(plan_within(cal->close_slow_excess_q12, from_raw,
                                                    step_unm, gear, cal), plan, longest);
            slow_plan = plan + (((slow_within - plan) * slow_q8) / 256);
        }
        int64_t span = (cal->close_weak_span_q12 > 1) ? cal->close_weak_span_q12 : 1;
        int64_t weak_q8 = clamp(((friction_q12 - 4096) * 256) / span, 0, 256);
        int64_t weak_plan = plan;
        if ((weak_q8 > 0) && (cal->close_weak_span_q12 > 0)) {
            int64_t within = clamp(plan_within(cal->close_weak_excess_q12, from_raw, step_unm,
                                               gear, cal), plan, longest);
            weak_plan = plan + (((within - plan) * weak_q8) / 256);
        }
        result = clamp((slow_plan > weak_plan) ? slow_plan : weak_plan, plan, longest);
    }
    return result;
}

/* planned_closing.offset_share_q8: the re-engagement offset's share (Q8), the gear's while the
 * plan runs, rising to all of it over close_du_slew_steps past the plan */
static int64_t offset_share_q8(const ecu_gear_cal_t *gear, int64_t planned, int64_t past,
                               const ecu_cal_t *cal)
{
    int64_t n = cal->close_du_slew_steps;
    int64_t share = 256;
    if (gear != NULL) {
        if (planned != 0) {
            share = gear->close_du_q8;
        } else if (n > 0) {
            int64_t done = clamp(past, 0, n);
            share = ((gear->close_du_q8 * (n - done)) + (256 * done)) / n;
        } else {
            share = 256;
        }
    }
    return share;
}

/* core._planned: a tip-in's planned closing (the caller then ramps to idle as it does) */
static void planned_closing(ecu_state_t *w, const signals_t *s, int64_t du, int64_t k,
                            const ecu_cal_t *cal)
{
    int64_t plan = plan_steps_for((int64_t)w->event_steps - w->steps, slow_share_q8(w, cal),
                                  applied_scale(w->friction_scale_q12, cal),
                                  w->close_from_raw, (s->tf_cnm - w->event_tf_cnm) * 10000,
                                  s->gear, cal);
    int64_t planned;
    int64_t rate_q8;
    int64_t behind;
    int64_t integ;
    int64_t push;
    int64_t share;
    int64_t tc;
    closing_plan(w->steps, w->close_from_raw, plan, s->gear, cal, &planned, &rate_q8);
    behind = clamp(abs64(s->slip) - planned, -32767, 32767);
    integ = integrate(w->integ, slip_scaled(behind, s->gear), k,
                      w->clamp_raw >= cal->clamp_max_raw, w->tc_unm <= 0, cal);
    w->close_p_unm = narrow(behind_torque(w->close_p_unm, behind, w, cal));
    push = clamp((int64_t)w->close_p_unm + planned_excess(rate_q8, s->gear, cal), -TC_MAX_UNM,
                 TC_MAX_UNM);
    /* the gear's share of the re-engagement offset (core._planned) */
    share = mul_shift_round(du, offset_share_q8(s->gear, planned, (int64_t)w->steps - plan, cal), 8);
    tc = corrected_torque(feedforward_now(w, s, share, cal) + push, integ, k, cal);
    store_closing(w, s, cal, k, du, integ, tc, planned == 0);
}

static void mode_reengage(ecu_state_t *w, const signals_t *s, const ecu_cal_t *cal)
{
    int64_t full = cal->clamp_max_raw;
    int64_t k = gain(w->event_mode, w->event_steps, cal, scale_of(s->gear));
    bool overdue = w->steps >= cal->reengage_timeout_steps;
    int64_t du;
    int64_t error;
    int64_t integ;
    int64_t tc;
    int64_t clamp_raw;
    if (overdue) { /* for good: to full clamp, and IDLE only once the clutch is locked there */
        w->ramping = true;
    }
    if (w->ramping) {
        int64_t target = overdue ? full : scaled_clamp(idle_clamp(s->tf_cnm, s->y, s->gear, cal),
                                                     w->friction_scale_q12, cal);
        int64_t up = ramp_up(w->clamp_raw, cal);
        int64_t held = (target > w->clamp_raw) ? target : w->clamp_raw;
        clamp_raw = (up < held) ? up : held;
        if (clamp_raw >= target && (!overdue || s->lock_count >= cal->lock_confirm_steps)) {
            w->mode = ECU_MODE_IDLE;
            w->steps = 0;
            w->integ = 0;
            w->reengage_du = 0;
            w->ramping = false;
            w->clamp_raw = narrow(clamp_raw);
            return;
        }
        w->gain = narrow(k);
        w->clamp_raw = narrow(clamp_raw);
        return;
    }
    du = reengage_accel_offset(w->reengage_du, s->slip, w->steps >= cal->reengage_escalate_steps,
                               cal);
    if ((cal->law == LAW_FEEDFORWARD) && (cal->close_plan_steps > 0) &&
        (w->event_mode != ECU_MODE_TIP_OUT)) {
        planned_closing(w, s, du, k, cal);
        return;
    }
    error = (cal->law == LAW_FEEDFORWARD) ? slip_closing(s->slip, w->steps, s->gear, cal)
                                          : s->u + du - s->y;
    integ = integrate(w->integ, error, k,
                      w->clamp_raw >= full ||
                          closing_too_fast(w->slip_prev_raw, s->slip, w->steps, cal),
                      w->tc_unm <= 0, cal);
    if (cal->law == LAW_FEEDFORWARD) {
        tc = corrected_torque(feedforward_now(w, s, du, cal) +
                                  slip_torque(s->slip, w->steps, cal, s->gear),
                              integ, k, cal);
    } else {
        tc = torque_from_integrator(integ, k, cal);
    }
    store_closing(w, s, cal, k, du, integ, tc, false);
}

static int32_t flag(bool set)
{
    int32_t value = 0;
    if (set) {
        value = 1;
    }
    return value;
}

static void outputs(const ecu_state_t *w, const signals_t *s, const ecu_inputs_t *x,
                    const ecu_cal_t *cal, ecu_outputs_t *out)
{
    /* the clamp-force servo: through an event only, on a valid, following, slow actuator */
    bool servo = is_measured(x) && is_event_mode(w->mode) && servo_engaged(w, cal);
    out->clamp_force_req_raw =
        servo ? narrow(servo_command(w->clamp_raw, x->clamp_actual_raw, cal)) : w->clamp_raw;
    out->intervention = flag((w->clamp_raw < cal->clamp_max_raw) && (w->mode != ECU_MODE_IDLE));
    out->mode = w->mode;
    out->fault_pedal = flag(!x->pedal_ok);
    out->fault_engine = flag(!x->engine_ok);
    out->fault_wheel_speed = flag(!x->wheels_ok);
    out->fault_transmission = flag(!x->trans_ok);
    out->fault_gradient = flag(!x->grade_ok);
    out->fault_actuator = flag(!is_measured(x));
    out->gain_raw = narrow(clamp(w->gain, 0, 65534));
    out->clutch_torque_cmd_raw = narrow(clamp(mul_shift_round(w->tc_unm, 6711, 26), 0, 65534));
    out->accel_desired_raw = narrow(clamp(s->u, -ACCEL_LIMIT, ACCEL_LIMIT));
    out->accel_measured_raw = narrow(clamp(s->y, -ACCEL_LIMIT, ACCEL_LIMIT));
    out->slip_raw = narrow(s->slip);
    out->implausible_events = w->implausible;
}

bool ecu_init(ecu_state_t *st, const ecu_cal_t *cal)
{
    int32_t i;
    int64_t nw = (int64_t)cal->accel_window_steps + cal->pedal_window_steps + cal->debounce_steps + 1;
    int64_t np = (int64_t)cal->pedal_window_steps + 1;
    int64_t nt = (int64_t)cal->pedal_window_steps + cal->debounce_steps + 1;
    if (cal->accel_window_steps < 1 || cal->pedal_window_steps < 1 || cal->debounce_steps < 1 ||
        nw > ECU_HIST_MAX) {
        return false;
    }
    st->mode = ECU_MODE_INIT;
    st->steps = 0;
    st->n_wheel = (int32_t)nw;
    st->n_pedal = (int32_t)np;
    st->n_torque = (int32_t)nt;
    for (i = 0; i < ECU_HIST_MAX; i++) {
        st->wheel_hist[i] = 0;
        st->pedal_hist[i] = 0;
        st->torque_hist[i] = 0;
    }
    st->debounce = 0;
    st->gain = 0;
    st->integ = 0;
    st->tc_unm = 0;
    st->reengage_du = 0;
    st->clamp_raw = cal->clamp_max_raw;
    st->lock_count = 0;
    st->ramping = false;
    st->good_count = 0;
    st->filled = 0;
    st->tf_prev_cnm = 0;
    st->event_mode = ECU_MODE_IDLE;
    st->event_steps = 0;
    st->feedforward = false;
    st->implausible = 0;
    st->ff_start_unm = 0;
    st->clamp_seen_raw = -1;
    st->clamp_sent_raw = 0;
    st->clamp_moved_raw = 0;
    st->clamp_lag_raw = 0;
    st->slip_prev_raw = 0;
    st->speed_prev_raw = -1;
    st->friction_scale_q12 = ECU_FRICTION_SCALE_ONE_Q12;
    st->event_tf_cnm = 0;
    st->event_slipped = false;
    st->close_from_raw = 0;
    st->close_p_unm = 0;
    return true;
}

void ecu_step(ecu_state_t *st, const ecu_inputs_t *in, const ecu_cal_t *cal,
              ecu_outputs_t *out)
{
    /* in place: the signals read the old counters before anything below changes them */
    signals_t s;
    read_signals(st, in, cal, &s);
    learn_friction(st, &s, in, cal);
    st->steps = narrow((int64_t)st->steps + 1);
    st->event_steps = narrow(clamp((int64_t)st->event_steps + 1, 0, 1048576));
    st->lock_count = narrow(s.lock_count);
    st->filled = narrow(s.filled);
    st->good_count = narrow(s.good);
    if (!s.inputs_ok && st->mode != ECU_MODE_INIT) {
        enter_fault(st, cal);
    } else if (is_control_mode(st->mode)) {
        mode_control(st, &s, cal);
    } else if (st->mode == ECU_MODE_INIT) {
        mode_init(st, &s, cal);
    } else if (st->mode == ECU_MODE_FAULT) {
        mode_fault(st, &s, cal);
    } else if (st->mode == ECU_MODE_IDLE) {
        mode_idle(st, &s, cal);
    } else {
        mode_reengage(st, &s, cal);
    }
    if (st->mode == ECU_MODE_IDLE || st->mode == ECU_MODE_INIT) {
        st->gain = 0;
        st->tc_unm = 0;
    }
    st->steps = narrow(clamp(st->steps, 0, 1048576));
    st->debounce = narrow(clamp(s.debounce, -255, 255));
    st->tf_prev_cnm = narrow(s.tf_cnm);
    st->slip_prev_raw = narrow(s.slip);
    st->speed_prev_raw = in->engine_ok ? narrow(clamp(in->engine_speed_raw, 0, 65535)) : -1;
    if (is_measured(in) && is_event_mode(st->mode)) { /* learn the actuator's lag in events */
        actuator_response(st, in->clamp_actual_raw);
        st->clamp_seen_raw = narrow(clamp(in->clamp_actual_raw, 0, 65535));
    } else {
        st->clamp_seen_raw = -1;
    }
    outputs(st, &s, in, cal, out);
    st->clamp_sent_raw = out->clamp_force_req_raw;
}
