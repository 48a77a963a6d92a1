"""Fixed-point helpers, exhaustively on small widths and by property on int32."""

from hypothesis import given, seed
from hypothesis import strategies as st

from ecu.fixed import INT32_MAX, INT32_MIN, clamp, mul_shift_round, sat_s32


def test_sat_s32_edges():
    assert sat_s32(INT32_MAX + 1) == INT32_MAX
    assert sat_s32(INT32_MIN - 1) == INT32_MIN
    assert sat_s32(-5) == -5


def test_clamp():
    assert clamp(5, 0, 3) == 3 and clamp(-5, 0, 3) == 0 and clamp(2, 0, 3) == 2


def test_mul_shift_round_is_round_half_away_from_zero_exhaustively():
    for a in range(-64, 65):
        for b in range(-8, 9):
            for shift in range(0, 5):
                exact = a * b / 2**shift
                expected = int(abs(exact) + 0.5) * (1 if exact >= 0 else -1)
                assert mul_shift_round(a, b, shift) == expected, (a, b, shift)


@seed(20261214)
@given(st.integers(INT32_MIN, INT32_MAX), st.integers(INT32_MIN, INT32_MAX),
       st.integers(0, 40))
def test_mul_shift_round_stays_int32_and_is_odd_symmetric(a, b, shift):
    r = mul_shift_round(a, b, shift)
    assert INT32_MIN <= r <= INT32_MAX
    if INT32_MIN < r < INT32_MAX:
        assert mul_shift_round(-a, b, shift) == -r
