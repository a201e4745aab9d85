"""`clover sim`: run the virtual CLOVER robot on a pty (or socket://) and print where it is."""
from __future__ import annotations

import argparse
import os
import signal
import sys

from clover_model import parse_assignment
from clover_msgs_py import settings
from clover_msgs_py.cli import run_alone

from .config import SimConfig, namespace  # noqa: F401 - namespace: the node's way in, kept here too
from .errors import SimInputError
from .faults import FaultConfig
from .firmware import FirmwareConfig
from .imu_synth import ImuConfig, McuClock
from .server import ServerConfig, SimServer
from .transport import PtyTransport, SocketTransport

FAST_SPEED = 10.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """`clover sim`'s options: one per SimConfig setting (the node's parameters), plus the run's own."""
    settings.add_arguments(p, SimConfig)
    p.add_argument('--fast', action='store_true',
                   help=f'run faster than real time (x{FAST_SPEED:g}, or --speed)')
    p.add_argument('--duration', metavar='S', type=float, help='stop after S s of simulation time')
    p.add_argument('--exit-on-stdin-eof', action='store_true', help=argparse.SUPPRESS)


def register(subparsers) -> None:
    """Entry point of the `clover.commands` group."""
    p = subparsers.add_parser('sim', help='run the virtual robot on a pty / socket',
                              description=__doc__)
    add_arguments(p)
    p.set_defaults(func=run)


def _overrides(items) -> dict:
    return dict(parse_assignment(text) for text in items)


# options the firmware-in-the-loop robot cannot honour: link faults are the Python robot's ...
FIRMWARE_UNSUPPORTED = {'socket': None, 'drop_rate': 0.0, 'flip_rate': 0.0, 'latency': 0.0,
                        'burst': 0, 'link_drop_after': None, 'reboot_after': None}
# ... and the MCU model's settings are the firmware's own (its micros() clock, its watchdog)
FIRMWARE_OWN = {'clock_offset': 0.0, 'clock_drift_ppm': 0.0, 'watchdog_ms': 300.0}


def profile_of(args):
    """The jump profile the options ask for (--params, --set): the model's jump and its mechanics."""
    from . import jump_profile
    return jump_profile.build_profile(jump_profile.load(args.params, _overrides(args.set)))


def build(args, on_truth=None, log=None, profile=None):
    """A SimServer (or FirmwareServer with --firmware) from parsed options; raises SimInputError.
    `profile`: profile_of(args), when the caller built it elsewhere (clover_sim.serve_process)."""
    settings.from_namespace(SimConfig, args)       # type, range, choices of every option
    speed = args.speed if args.speed is not None else (FAST_SPEED if args.fast else 1.0)
    if not speed > 0:
        raise SimInputError(f'speed {speed:g} must be > 0')
    if profile is None:
        profile = profile_of(args)
    imu = ImuConfig(imu_rate=float(args.imu_rate), accel_range_g=args.accel_range_g,
                    accel_noise=args.accel_noise, gyro_noise=args.gyro_noise)
    if getattr(args, 'firmware', None):
        return _build_firmware(args, speed, profile, imu, on_truth, log)
    fw = FirmwareConfig(imu=imu, clock=McuClock(args.clock_offset, args.clock_drift_ppm),
                        seed=args.seed, watchdog_ms=args.watchdog_ms,
                        reel_max_speed=args.reel_max_speed)
    faults = FaultConfig(drop_rate=args.drop_rate, flip_rate=args.flip_rate, latency=args.latency,
                         burst=args.burst, link_drop_after=args.link_drop_after,
                         link_drop_count=args.link_drop_count, link_down=args.link_down,
                         reboot_after=args.reboot_after, direction=args.fault_direction,
                         seed=args.seed)
    server_cfg = ServerConfig(speed=speed, auto_redock=args.auto_redock, truth_json=args.truth_json,
                              stdin_commands=True, exit_on_stdin_eof=args.exit_on_stdin_eof,
                              tx_log=getattr(args, 'tx_log', False))
    if args.auto_redock is not None and args.auto_redock < 0:
        raise SimInputError('--auto-redock must be >= 0 s')
    if args.socket is not None:
        if not 0 <= args.socket <= 65535:
            raise SimInputError(f'--socket {args.socket} is not a TCP port')
        transport = SocketTransport(args.socket)
    else:
        transport = PtyTransport(args.link)
    return SimServer(fw, profile, transport, faults, server_cfg, on_truth=on_truth, log=log)


def _build_firmware(args, speed, profile, imu, on_truth, log):
    """The firmware-in-the-loop server; refuses options only the Python robot implements."""
    from .avr.server import FilConfig, FirmwareServer
    def changed(table):
        return [name for name, default in table.items()
                if getattr(args, name, default) not in (default, None)]
    bad = changed(FIRMWARE_UNSUPPORTED)
    if bad:
        raise SimInputError('--firmware does not support --' + ', --'.join(b.replace('_', '-') for b in bad)
                            + ' (link faults are the Python virtual robot\'s)')
    own = changed(FIRMWARE_OWN)
    if own:
        (log or (lambda text: print(text, file=sys.stderr, flush=True)))(
            'sim: --firmware: not applied: --' + ', --'.join(o.replace('_', '-') for o in own)
            + " (the firmware's own micros() clock and watchdog)")
    if args.auto_redock is not None and args.auto_redock < 0:
        raise SimInputError('--auto-redock must be >= 0 s')
    cfg = FilConfig(elf=args.firmware, speed=speed, reel_max_speed=args.reel_max_speed,
                    seed=args.seed, link=args.link, auto_redock=args.auto_redock,
                    truth_json=args.truth_json, stdin_commands=True,
                    exit_on_stdin_eof=args.exit_on_stdin_eof)
    return FirmwareServer(cfg, profile, imu, on_truth=on_truth, log=log)


def run(args) -> int:
    """Handler of `clover sim`: print the device path first, serve until signalled."""
    server = build(args)
    print(server.transport.path, flush=True)

    def _stop(signum, frame):
        server.stop()
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        server.run(args.duration)
    finally:
        server.transport.remove_link()
        server.transport.close()
        if hasattr(server, 'loop_stats'):
            server.log(f'sim: firmware: {len(server.truths)} jumps, t={server.t:.2f} s; '
                       f'main loop {server.loop_stats()}; IMU reads {server.imu_timing()}')
            sys.stderr.flush()
            os._exit(0)      # simavr's uart_pty thread cannot be stopped cleanly from Python
        timing = server.timing()
        inj = server.injected()
        server.log(f'sim: {len(server.fw.truths)} jumps, t={server.t:.2f} s; timing {timing}; '
                   f'injected {inj}')
    return 0


if __name__ == '__main__':
    sys.exit(run_alone(register, 'sim'))
