"""Safety that does not depend on the main loop or the PC (docs/firmware.md, "Safety"), checked
against every robot on bytes, plus the sim's record of what the robot drove (truth `drive_log`:
(t, bridge drive 0..1, nSLEEP) at each change, and `commands`: (t, line) of each injection).

Fault injection by sim commands (docs/sim.md): `unlatch` (the latch opened by hand), `hang`
(the firmware's main loop stops: a CLOVER_TEST_HANG build for the AVR), `bridge-fault` /
`bridge-ok` (the DRV8833 pulls nFAULT low / lets go), `battery MV`, `vcc MV` (the 5 V rail).
"""
from __future__ import annotations

import time

import pytest

from . import wire
from .link import float32

pytestmark = pytest.mark.process

S, R, F, E, P, RC = wire.STATE, wire.RESULT, wire.FAULT, wire.EVENT, wire.PARAM, wire.RESET_CAUSE
WIND_CAP_S = 5.3          # firmware/src/board.h WIND_CAP_MS
WDT_REEL_OFF_S = 0.150    # the promise: the reel off within 150 ms of a hung loop


def stream(link, rate=50, fields=4):
    assert link.result('STREAM', rate, fields) == 'OK'


def _event(link, kind, since, timeout=3.0):
    """The first EVENT of `kind` from `since` on, within `timeout` s of the robot's clock."""
    return link.wait_robot(lambda r: r.name == 'EVENT' and r.f['kind'] == E[kind], timeout, since=since).f


def _status_where(link, pred, timeout=2.0):
    """The first STATUS from now on whose fields satisfy pred."""
    return link.wait(lambda r: r.name == 'STATUS' and pred(r.f), timeout, since=link.mark()).f


def _truth_where(robot, pred, timeout=8.0) -> dict:
    """The sim's truth file once pred(doc) holds (it is rewritten every second)."""
    deadline = time.monotonic() + timeout
    while True:
        doc = robot.sim.truth()
        if doc and pred(doc):
            return doc
        if time.monotonic() > deadline:
            raise AssertionError(f'truth never satisfied the condition: {doc.get("drive_log")}, '
                                 f'{doc.get("commands")}')
        time.sleep(0.1)


def _command_time(doc, word) -> float:
    return [t for t, line in doc['commands'] if line == word][-1]


def _asleep_after(doc, t0) -> float | None:
    """Time of the first drive-log entry at or after t0 with the bridge off and asleep (nSLEEP 0)."""
    return next((t for t, drive, nsleep in doc['drive_log'] if t >= t0 - 1e-9 and drive == 0 and nsleep == 0), None)


def _drive_off_after(doc, t0) -> tuple[float, int] | None:
    """(time, nSLEEP) of the first bridge-off entry of the drive log at or after t0."""
    for t, drive, nsleep in doc['drive_log']:
        if t >= t0 - 1e-9 and drive == 0:
            return t, nsleep
    return None


def _winding(robot, link, speed=100, duration=20000):
    assert link.result('ARM') == 'OK'
    assert link.result('REEL_WIND', speed, duration) == 'OK'
    _status_where(link, lambda f: f['reel'] == 1 and f['state'] == S['WINDING'])


# ---- the hardware watchdog and the latch interrupt ---------------------------------------------

def test_hung_loop_turns_the_reel_off_within_150ms(hang_robot):
    robot, link = hang_robot, hang_robot.link
    link.heartbeats(0.1)
    stream(link)
    _winding(robot, link)
    mark = link.mark()
    robot.command('hang')
    boot = _event(link, 'BOOT', mark, 3.0)                 # the watchdog reset the MCU
    assert boot['value'] == RC['WATCHDOG'], boot
    doc = _truth_where(robot, lambda d: any(line == 'hang' for _, line in d.get('commands', ()))
                       and _asleep_after(d, _command_time(d, 'hang')) is not None)
    t_hang = _command_time(doc, 'hang')
    t_off, _ = _drive_off_after(doc, t_hang)
    assert t_off - t_hang <= WDT_REEL_OFF_S, (t_hang, t_off)
    # and the bridge asleep by the reset, in the same bound (the first drive-off may be an earlier
    # stop that keeps nSLEEP high: seen beside a CPU hog, heartbeats late)
    t_sleep = _asleep_after(doc, t_hang)
    assert t_sleep - t_hang <= WDT_REEL_OFF_S, (t_hang, t_sleep, doc['drive_log'][-8:])
    stream(link)                                            # a reboot stops the streams
    st = _status_where(link, lambda f: True, 3.0)
    assert st['reel'] == 0 and st['state'] == S['IDLE']     # rebooted, on the dock, reel off


def test_latch_release_stops_the_reel_in_the_interrupt(hang_robot):
    """With the main loop hung, the latch edge alone must stop the reel (within 5 ms, not the
    watchdog's 64 ms); the watchdog reset afterwards proves the loop did hang."""
    robot, link = hang_robot, hang_robot.link
    link.heartbeats(0.1)
    stream(link)
    _winding(robot, link)
    mark = link.mark()
    robot.sim.proc.stdin.write(b'hang\nunlatch\n')         # one write: the same instant
    robot.sim.proc.stdin.flush()
    boot = _event(link, 'BOOT', mark, 3.0)
    assert boot['value'] == RC['WATCHDOG'], boot
    doc = _truth_where(robot, lambda d: any(line == 'unlatch' for _, line in d.get('commands', ()))
                       and _drive_off_after(d, _command_time(d, 'unlatch')))
    t_open = _command_time(doc, 'unlatch')
    t_off, _ = _drive_off_after(doc, t_open)
    assert t_off - t_open <= 0.005, (t_open, t_off)


def test_hand_opened_latch_refuses_the_wind(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    assert link.result('ARM') == 'OK'
    mark = link.mark()
    robot.command('unlatch')
    _event(link, 'LATCH_RELEASE', mark)
    assert link.result('REEL_WIND', 500, 20000) == 'BAD_STATE'
    st = _status_where(link, lambda f: True)
    assert st['reel'] == 0 and st['state'] in (S['RELEASED'], S['LANDED'])
    _event(link, 'LANDING', mark)                            # no take-off: "not detected"
    assert link.result('REEL_WIND', 500, 20000) == 'BAD_STATE'
    assert link.result('ARM') == 'BAD_STATE'
    mark = link.mark()
    robot.command('redock')                                  # latch closed again
    _event(link, 'REDOCK', mark)
    assert link.result('ARM') == 'OK'
    assert link.result('REEL_WIND', 100, 20000) == 'OK'


# ---- commands that make the robot safe ----------------------------------------------------------

def test_safety_commands_run_after_a_v1_probe(robot):
    """ESTOP, REEL_STOP and DISARM run whatever HELLO came last (a v2 driver's handshake retry
    sends a protocol-1 probe, after which every other command answers VERSION)."""
    if robot.version < 2:
        return
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    _winding(robot, link)
    mark = link.mark()
    link.send('HELLO', 1, 0x1234, version=1)
    link.wait(lambda r: r.name == 'HELLO_REPLY', 1.0, since=mark)
    assert link.result('ARM') == 'VERSION'
    assert link.result('REEL_STOP') == 'OK'
    st = _status_where(link, lambda f: True)
    assert st['reel'] == 0 and st['state'] == S['ARMED']
    assert link.result('DISARM') == 'OK'
    assert _status_where(link, lambda f: True)['state'] == S['IDLE']
    assert link.result('ESTOP') == 'OK'
    st = _status_where(link, lambda f: True)
    assert st['state'] == S['FAULT'] and st['faults'] & F['ESTOP']


def test_estop_is_never_answered_from_the_duplicate_table(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    estop_id = link.next_id()
    assert link.result('ESTOP', cmd_id=estop_id) == 'OK'
    assert link.result('DISARM') == 'OK'
    assert link.result('ARM') == 'OK'
    assert _status_where(link, lambda f: True)['state'] == S['ARMED']
    assert link.result('ESTOP', cmd_id=estop_id) == 'OK'      # the same id: executed again
    st = _status_where(link, lambda f: True)
    assert st['state'] == S['FAULT'] and st['faults'] & F['ESTOP']


def test_hello_with_a_new_nonce_clears_the_duplicate_table(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    nonce = 0x5EED0001
    link.hello(nonce=nonce)
    arm_id = link.next_id()
    assert link.result('ARM', cmd_id=arm_id) == 'OK'
    assert link.result('DISARM') == 'OK'
    link.hello(nonce=nonce)                                   # the same connection's retry
    assert link.result('ARM', cmd_id=arm_id) == 'OK'          # answered from the table...
    assert _status_where(link, lambda f: True)['state'] == S['IDLE']   # ...not run
    link.hello(nonce=nonce + 1)                               # a new connection
    assert link.result('ARM', cmd_id=arm_id) == 'OK'
    assert _status_where(link, lambda f: True)['state'] == S['ARMED']  # run


def test_watchdog_ms_is_limited_and_fixed_while_armed(robot):
    link = robot.link
    link.heartbeats(0.1)

    def set_(value):
        cid, mark = link.next_id(), link.mark()
        res = link.result('SET_PARAM', P['WATCHDOG_MS'], value, cmd_id=cid)
        return res, link.param_reply(cid, mark)['value']

    for bad in (10.0, 99.0, 1001.0, 3.6e6):
        assert set_(bad) == ('RANGE', 300.0), bad
    assert set_(100.0) == ('OK', 100.0)
    assert set_(1000.0) == ('OK', 1000.0)
    assert set_(450.5) == ('OK', float32(450.5))
    assert link.result('ARM') == 'OK'
    assert set_(300.0) == ('BUSY', float32(450.5))
    assert link.result('REEL_WIND', 100, 20000) == 'OK'
    assert set_(300.0) == ('BUSY', float32(450.5))
    assert link.result('DISARM') == 'OK'
    assert set_(300.0) == ('OK', 300.0)


# ---- the bridge, the wind cap, the battery -----------------------------------------------------

def test_wind_is_capped_by_the_firmware(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    assert link.result('ARM') == 'OK'
    mark = link.mark()
    pc = time.monotonic_ns()
    link.send('HEARTBEAT', pc)                 # its TIME_ECHO stamps the wind start on the MCU
    assert link.result('REEL_WIND', 100, 65535) == 'OK'      # 10 % speed: no release before the cap
    echo = link.wait(lambda r: r.name == 'TIME_ECHO' and r.f['pc_time_ns'] == pc, 1.0, since=mark).f
    ev = _event(link, 'REEL_TIMEOUT', mark, WIND_CAP_S + 3.0)
    dt = ((ev['t_us'] - echo['mcu_rx_us']) % (1 << 32)) / 1e6
    assert WIND_CAP_S - 0.01 <= dt <= WIND_CAP_S + 0.2, dt
    assert ev['value'] == 1                    # the firmware's cap ended it, not the PC's duration
    assert _status_where(link, lambda f: True)['reel'] == 0


def test_bridge_fault_is_latched_and_survives_arm_while_present(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    _winding(robot, link)
    robot.command('bridge-fault')
    st = _status_where(link, lambda f: f['state'] == S['FAULT'])
    assert st['faults'] & F['BRIDGE'] and st['reel'] == 0
    assert link.result('DISARM') == 'OK'
    assert link.result('ARM') == 'FAULT'       # nFAULT still low: the fault stays
    assert link.result('ARM') == 'FAULT'
    robot.command('bridge-ok')
    deadline = time.monotonic() + 3.0
    while link.result('ARM') != 'OK':          # the sim applies the command at its next pass
        assert time.monotonic() < deadline, 'ARM never cleared the fault after nFAULT went high'
    st = _status_where(link, lambda f: True)
    assert st['state'] == S['ARMED'] and st['faults'] == 0


def test_bridge_sleeps_unless_winding(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    doc = _truth_where(robot, lambda d: 'drive_log' in d)
    assert all(nsleep == 0 for _, _, nsleep in doc['drive_log']), doc['drive_log']   # idle: asleep
    _winding(robot, link)
    doc = _truth_where(robot, lambda d: d['drive_log'] and d['drive_log'][-1][1] > 0)
    assert doc['drive_log'][-1][2] == 1                                            # awake to wind
    assert link.result('ESTOP') == 'OK'
    doc = _truth_where(robot, lambda d: d['drive_log'][-1][1] == 0)
    assert doc['drive_log'][-1][2] == 0                                            # e-stop: asleep


def test_low_battery_refuses_the_wind(robot):
    link = robot.link
    link.heartbeats(0.1)
    stream(link)
    assert link.result('ARM') == 'OK'
    robot.command('battery 6700')                # 3.35 V per cell: above the fault, below winding
    _status_where(link, lambda f: f['battery_mv'] < 6800)
    assert link.result('REEL_WIND', 500, 2000) == 'LOW_BATTERY'
    assert _status_where(link, lambda f: True)['reel'] == 0
    robot.command('battery 7400')
    _status_where(link, lambda f: f['battery_mv'] > 7000)
    assert link.result('REEL_WIND', 100, 2000) == 'OK'


def test_battery_reading_does_not_sag_with_the_5v_rail(robot):
    """The battery divider is read against AVcc, and AVcc against the 1.1 V bandgap: a 4.5 V rail
    must not read as a 10 % fuller pack."""
    link = robot.link
    stream(link)
    robot.command('vcc 4500')
    mark = link.mark()
    link.wait(lambda r: r.name == 'STATUS', 1.0, since=mark)
    sts = [_status_where(link, lambda f: True)['battery_mv'] for _ in range(3)]
    assert all(abs(mv - 7400) <= 7400 * 0.02 for mv in sts), sts
