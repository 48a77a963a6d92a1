"""A tip-out behind a slow actuator is a race: the clutch slips only while its capacity is
below the falling engine torque, and a first-order actuator lowers it at most at C/tau. The
feed-forward law starts the race sooner and closer: it starts a tip-out after one window of
falling pedal (the engine torque's fall confirms it: ecu.modes.torque_follows), and its
idle clamp is the larger of margin x carried + 2 N m and carried + offset, not their sum
(hil/studies/release_bound.py and bench/bench_release_race.py measure the race)."""

from settled import settled

from ecu.calibration import IDLE_SUM, calibrate
from ecu.core import EcuInputs, step
from ecu.modes import IDLE, TIP_OUT
from hil.analysis.kpi import trace_kpis
from hil.rig.mil import run
from hil.vehicle import vehicle_data
from plant.params import default_params
from plant.scenario import load_scenario

FF = calibrate(vehicle_data(default_params()), law="feedforward")
PAPER = calibrate(vehicle_data(default_params()))
SUM_FORM = FF.with_changes(idle_form=IDLE_SUM)
TWO_WINDOWS = FF.with_changes(tip_out_debounce_steps=0)
BEFORE = FF.with_changes(idle_form=IDLE_SUM, tip_out_debounce_steps=0)


def _windows_to_tip_out(cal) -> int:
    """Periods from the first fast pedal fall to TIP_OUT, the engine torque falling with it."""
    st = settled(cal, IDLE, 200, 9000)  # 90 N m
    pedal, torque = 200, 1900
    for n in range(1, 20):
        pedal, torque = max(pedal - 30, 30), max(torque - 200, 1100)
        x = EcuInputs(pedal_raw=pedal, engine_speed_raw=6000, engine_torque_raw=torque,
                      wheel_fl_raw=4000, wheel_fr_raw=4000, trans_speed_raw=6000, gear_raw=1)
        st, _ = step(st, x, cal)
        if st.mode == TIP_OUT:
            return n
    raise AssertionError("no tip-out")


def test_the_feedforward_law_starts_a_tip_out_a_window_sooner_than_the_papers():
    assert FF.tip_out_debounce_steps == 1 < FF.debounce_steps
    assert _windows_to_tip_out(FF) == 1
    assert _windows_to_tip_out(PAPER) == _windows_to_tip_out(TWO_WINDOWS) == 2


def test_a_tip_out_behind_a_50_ms_actuator_stays_inside_its_target_in_every_gear():
    """S3 with a 50 ms actuator: inside the 5 % tip-out target in gears 1-3 with both the
    sooner start and the idle clamp's larger form (2.1 / 2.7 / 3.2 %, measured), outside it in
    2nd and 3rd gear before both (4.9 / 10.5 / 7.4 %) and with the sooner start alone (4.0 /
    10.5 / 7.4 %). Since hil tune cut the idle offset 24.6 -> 7.2 N m the larger form alone
    is inside too, but higher (2.6 / 3.2 / 4.6 %)."""
    for gear in (1, 2, 3):
        s3 = load_scenario("tip-out").with_overrides(duration_s=3.0, gear=gear)
        peaks = {name: trace_kpis(run(s3, cal, actuator_tau_s=0.05))["shunt_pct"]
                 for name, cal in (("ff", FF), ("before", BEFORE), ("sum", SUM_FORM),
                                   ("two", TWO_WINDOWS))}
        assert peaks["ff"] < min(5.0, peaks["before"], peaks["sum"], peaks["two"]), (gear, peaks)
        if gear > 1:
            assert min(peaks["before"], peaks["two"]) > 5.0, (gear, peaks)
