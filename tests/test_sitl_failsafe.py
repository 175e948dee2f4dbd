"""Built-in SITL failsafes: GCS heartbeat loss (FS_GCS_*) and a battery that drains in flight."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_client import hover, start_sitl, wait_sim


def _flying(**config):
    sitl, client = start_sitl(speedup=20.0, ekf_ready_s=1.0, **config)
    hover(sitl, client, 1.5)
    return sitl, client


def test_gcs_heartbeat_loss_switches_to_rtl_after_fs_gcs_timeout():
    sitl, client = _flying(params={"FS_GCS_ENABLE": 1, "RTL_ALT": 300})
    try:
        assert sitl.state.mode == "GUIDED"
        client.heartbeat_on.clear()
        stopped_s = sitl.sim_time_s
        state = wait_sim(sitl, lambda s: s.mode == "RTL", 10.0, "failsafe RTL")
        failsafe_s = next(t_s for t_s, _, text in sitl.statustexts if text == "GCS Failsafe")
        assert state.gcs_failsafe and 4.0 < failsafe_s - stopped_s < 6.2
        hb = client.wait_message("HEARTBEAT", since=client.count(),
                                 where=lambda m: m.custom_mode == mavlink.COPTER_MODE_RTL)
        assert hb.system_status == mavlink.MAV_STATE_CRITICAL
        client.wait_for(lambda: (mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe") in client.statustexts(), 2.0,
                        "GCS Failsafe text")
        client.heartbeat_on.set()
        wait_sim(sitl, lambda s: not s.gcs_failsafe, 5.0, "failsafe cleared")
        assert sitl.state.mode == "RTL", "the failsafe mode is kept after the GCS returns"
    finally:
        client.close()
        sitl.stop()


def test_fs_gcs_enable_5_lands_and_other_systems_do_not_count_as_the_gcs():
    sitl, client = _flying(params={"FS_GCS_ENABLE": 5, "MAV_GCS_SYSID": 254})
    try:
        # Our client is system 255, not the configured GCS: ArduCopter never saw "its" GCS, so no failsafe.
        client.heartbeat_on.clear()
        start_s = sitl.sim_time_s
        wait_sim(sitl, lambda s: s.sim_time_s > start_s + 8.0, 10.0, "time passes")
        assert sitl.state.mode == "GUIDED" and not sitl.state.gcs_failsafe
        client.set_param("MAV_GCS_SYSID", 255)
        client.heartbeat_on.set()
        wait_sim(sitl, lambda s: s.gcs_heartbeat_age_s < 1.0, 10.0, "heartbeats seen")
        client.heartbeat_on.clear()
        wait_sim(sitl, lambda s: s.mode == "LAND", 10.0, "failsafe LAND")
    finally:
        client.close()
        sitl.stop()


def test_battery_drains_with_flight_time_and_sag_is_reported():
    sitl, client = _flying()
    try:
        before = sitl.state
        assert before.battery_current_a > 20.0
        wait_sim(sitl, lambda s: s.sim_time_s > before.sim_time_s + 30.0, 40.0, "30 s of hover")
        after = sitl.state
        assert after.battery_consumed_mah - before.battery_consumed_mah > 150   # ~28 A for 30 s = 233 mAh
        assert after.battery_remaining_pct < before.battery_remaining_pct
        sitl.faults.battery_sag_v = 1.5
        # a SYS_STATUS already on its way when the sag began still carries the old voltage
        client.wait_message("SYS_STATUS", since=client.count(), timeout_s=2.0,
                            where=lambda m: m.voltage_battery < (after.battery_voltage_v - 1.0) * 1000)
    finally:
        client.close()
        sitl.stop()


def test_low_battery_reports_and_takes_the_batt_fs_low_act_action():
    sitl, client = _flying(params={"BATT_FS_LOW_ACT": 2, "BATT_LOW_TIMER": 2, "RTL_ALT": 300})
    try:
        sitl.faults.battery_sag_v = 2.0          # 12.6 V pack pulled under BATT_LOW_VOLT 10.5 V
        state = wait_sim(sitl, lambda s: s.mode == "RTL", 5.0, "battery failsafe RTL")
        assert state.battery_voltage_v < 10.5
        client.wait_for(lambda: any(t.startswith("Battery 1 is low") for _, t in client.statustexts()), 2.0,
                        "low battery text")
        status = client.wait_message("BATTERY_STATUS", since=client.count())
        assert status.charge_state == mavlink.MAV_BATTERY_CHARGE_STATE_LOW
    finally:
        client.close()
        sitl.stop()
