"""The feed-forward law without the planned closing (close_plan_steps 0), with the values it
was last calibrated with before the plan: the mechanisms here still close every tip-out, and
every tip-in of a calibration without a plan. hil tune now tunes the shipped values with the
plan on, where a tip-in's control ends at 0.2 s whatever the control phase, so those values
say nothing about a closing without it (the tuner's 0.8 s phase relocks S1 in 2nd gear at
1.89 s there)."""

from ecu.calibration import calibrate
from hil.vehicle import vehicle_data
from plant.params import default_params

#: the closing before the plan, the ramp before the rise, at the values of then
UNPLANNED_FF = calibrate(vehicle_data(default_params()), law="feedforward").with_changes(
    close_plan_steps=0, ff_rise_unm=0, control_steps=72, slip_target_raw=352,
    slip_release_q16=1349, ff_start_q8=164, idle_offset_unm=24_602_864, reengage_du_max=55,
    reengage_du_min=55, close_rate_reengage_raw=10, gain_tip_in=155, gain_backlash=155,
    gain_tip_out=155)
