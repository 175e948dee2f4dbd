"""The built-in SITL's velocity loop integrates like ArduCopter's: a steady wind does not hold the
vehicle off its point, and the integrator does not push it past its speed limit."""
from sim.sitl.dynamics import Gains, PointMass, Setpoint

DT_S = 0.005


def test_a_steady_wind_is_held_against_on_a_point() -> None:
    body = PointMass(0.0, 0.0, -1.5, 0.0)
    hold = Setpoint(north_m=0.0, east_m=0.0, down_m=-1.5, speed_xy_mps=1.0)
    for _ in range(int(20.0 / DT_S)):
        body.step(hold, Gains(), DT_S, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    # a proportional loop alone sits 0.15 m downwind in 1 m/s
    assert abs(body.n) < 0.03


def test_a_long_move_stays_under_the_speed_limit() -> None:
    body = PointMass(0.0, 0.0, -1.5, 0.0)
    move = Setpoint(north_m=6.0, east_m=0.0, down_m=-1.5, speed_xy_mps=0.5)
    peak_mps = 0.0
    for _ in range(int(30.0 / DT_S)):
        body.step(move, Gains(), DT_S, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        peak_mps = max(peak_mps, abs(body.vn))
    assert peak_mps <= 0.5 * 1.02
    assert abs(body.n - 6.0) < 0.02
