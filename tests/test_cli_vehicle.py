"""`xdrone vehicle` as a user runs it: options, the ready line, clean stop on SIGTERM and Ctrl-C."""

from __future__ import annotations

import signal
import time

import pytest

from autopilot.runner import parse_speedup
from cli_support import one_line_error, run_in_process
from mavlink_support import VehicleProcess, client, free_udp_port, wait_msg


def run_cli(*args: str):
    """`xdrone vehicle ARGS` in this process: these options are refused before the vehicle starts."""
    return run_in_process("vehicle", *args)


@pytest.mark.parametrize("args,needle", [
    (["--speedup", "fast"], "--speedup"),
    (["--speedup", "-2"], "--speedup"),
    (["--home", "1,2"], "--home"),
    (["--home", "95,0,10"], "--home"),
    (["--mailboxes", "5,5;80,3"], "--mailboxes"),
    (["--mailboxes", "5;5"], "--mailboxes"),
    (["--link", "udpin:localhost"], "link"),
    (["--params", "/nonexistent/params.parm"], "--params"),
    (["--gps-noise", "-1"], "--gps-noise"),
    (["--duration", "0"], "--duration"),
    (["--stream-cap", "nan"], "--stream-cap"),
    (["--wind-seed", "1.5"], "--wind-seed"),
    (["--control-rate", "25"], "--control-rate"),
    (["--control-rate", "fast"], "--control-rate"),
])
def test_bad_options_are_one_line_errors_with_exit_2(args, needle):
    one_line_error(run_cli(*args), needle)


def test_bad_parameter_file_names_the_line(tmp_path):
    bad = tmp_path / "bad.parm"
    bad.write_text("FENCE_ALT_MAX 20\nNOT_A_PARAM 3\n")
    res = run_cli("--params", str(bad), "--link", f"udpin:127.0.0.1:{free_udp_port()}")
    assert res.returncode == 2 and "bad.parm:2" in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_parse_speedup():
    assert parse_speedup("max") is None and parse_speedup("1") == 1.0 and parse_speedup("12.5") == 12.5
    for bad in ("0", "-1", "nan", "x", ""):
        with pytest.raises(ValueError):
            parse_speedup(bad)


def fresh(conn, kind):
    """The next `kind` message sent after now (what queued up while we were away is skipped)."""
    while conn.recv_match(blocking=False) is not None:
        pass
    return wait_msg(conn, kind, timeout=5)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_ready_line_params_file_and_clean_stop(tmp_path, sig):
    params = tmp_path / "vehicle.parm"
    params.write_text("# test\nFENCE_ALT_MAX 22\nWPNAV_SPEED 400\n")
    veh = VehicleProcess("--params", str(params), "--mailboxes", "10.5,20.5", "--respawn", links=2, speedup="1")
    conn = None
    try:
        assert len(veh.ports) == 2
        for port in veh.ports:
            conn = client(port)
            hb = wait_msg(conn, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, 10)
            assert hb is not None
            conn.mav.param_request_read_send(1, 1, b"FENCE_ALT_MAX", -1)
            pv = wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "FENCE_ALT_MAX", 5)
            assert pv.param_value == 22.0
            ds = wait_msg(conn, "DISTANCE_SENSOR", timeout=5)
            # the drone stands at the square's centre (20, 20) by default, the mailbox at (10.5, 20.5)
            assert abs(ds.current_distance - round((9.5 ** 2 + 0.5 ** 2) ** 0.5 * 100)) <= 5
            if port != veh.ports[0]:
                conn.close()
                conn = None
                continue
            # at --speedup 1 simulated time follows the wall clock
            s0, t0 = fresh(conn, "SYSTEM_TIME").time_boot_ms, time.monotonic()
            time.sleep(2.0)
            s1, t1 = fresh(conn, "SYSTEM_TIME").time_boot_ms, time.monotonic()
            assert abs((s1 - s0) / 1000.0 - (t1 - t0)) < 1.0
            conn.close()
            conn = None
        veh.proc.send_signal(sig)
        veh.proc.wait(15)
    finally:
        if conn is not None:
            conn.close()
        code = veh.stop()
    assert code == 0, veh.output()
    out = veh.output()
    assert "stopped after" in out and "Traceback" not in out, out


def test_wind_options_reach_the_vehicle_config():
    import argparse

    from xdrone.commands import vehicle as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    w = cmd.build_config(parser.parse_args(["--wind-speed", "8", "--wind-dir", "405", "--wind-gust", "3",
                                            "--wind-seed", "7"])).wind
    assert (w.speed_mps, w.from_deg, w.gust_sigma_mps, w.seed) == (8.0, 45.0, 3.0, 7)
    assert cmd.build_config(parser.parse_args([])).wind.seed == 1  # WindConfig's own default


def test_control_rate_reaches_the_vehicle():
    import argparse

    from autopilot.vehicle import Vehicle
    from xdrone.commands import vehicle as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    assert cmd.build_config(parser.parse_args([])).control_rate_hz == 20.0
    config = cmd.build_config(parser.parse_args(["--control-rate", "60"]))
    assert Vehicle(config).ctrl_dt == 4 / 240  # the controller steps every 4th physics tick


def test_start_puts_the_drone_inside_the_square_its_centre_by_default():
    """`--start N,E` is a point strictly inside the square, not on the fence's corner where home is."""
    import argparse

    from xdrone.commands import vehicle as cmd

    parser = argparse.ArgumentParser()
    cmd.add_arguments(parser)
    assert cmd.build_config(parser.parse_args([])).start_ne == (20.0, 20.0)
    assert cmd.build_config(parser.parse_args(["--start", "5,7"])).start_ne == (5.0, 7.0)
    for bad in ("0,5", "5,40", "-1,3", "5"):
        with pytest.raises(Exception):
            cmd.build_config(parser.parse_args([f"--start={bad}"]))
