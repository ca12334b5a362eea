"""``rover-nfs ports``: the serial ports of this computer, what each one is, and (``--probe``)
which one a vehicle answers on."""

from __future__ import annotations

import argparse
from typing import Any

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import positive_number

DESCRIPTION = """\
List the serial ports (USB telemetry radios, autopilot boards on USB, other serial devices)
with their USB vendor:product ids, what they most likely are and their descriptions, most
likely vehicle link first: the order in which --connect auto tries them. With --probe, each
one is opened at --baud and listened to for a vehicle's heartbeat.
"""

EPILOG = """\
exit codes:
  0 ports listed (with --probe: a vehicle answered on one), 5 no serial port found (with
  --probe: no vehicle answered), 2 bad arguments, 1 internal error

examples:
  rover-nfs ports
  rover-nfs ports --probe --baud 57600
  rover-nfs run field.json --connect auto --goal 120,40      # the port that answers
"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "ports", help="list the serial ports (telemetry radios, boards on USB)",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--probe", action="store_true",
                        help="open each port and listen for a vehicle's heartbeat")
    parser.add_argument("--baud", type=_baud, default=57600, metavar="N",
                        help="baud rate for --probe (default: 57600, SiK radios' rate)")
    parser.add_argument("--timeout", type=positive_number, default=3.0, metavar="S",
                        help="seconds to listen on each port with --probe (default: 3)")
    parser.set_defaults(handler=run)


def _baud(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected bits per second, e.g. 57600 (got {text!r})")
    return value


def run(args: argparse.Namespace) -> int:
    from rover_nfs.link import serial_ports

    ports = serial_ports.probe_order(serial_ports.list_ports())
    if not ports:
        print("no serial ports found: plug the telemetry radio (or the board's USB) in; on "
              "Linux it appears as /dev/ttyUSB* or /dev/ttyACM*")
        return ExitCode.LINK_ERROR
    width = max(len(port.device) for port in ports)
    kind_width = max(len(port.kind.value) for port in ports)
    answered = 0
    for port in ports:
        label = " ".join(w for w in (port.manufacturer, port.description) if w)
        serial = f" (serial number {port.serial_number})" if port.serial_number else ""
        print(f"{port.device:<{width}}  {port.kind.value:<{kind_width}}  "
              f"{port.usb_id or '-':<9}  {label}{serial}")
        if args.probe:
            answered += _probe(port.device, args.baud, args.timeout)
    if args.probe and not answered:
        return ExitCode.LINK_ERROR
    return ExitCode.OK


def _probe(device: str, baud: int, timeout_s: float) -> bool:
    from rover_nfs.link.serial_auto import probe_port

    connection, outcome = probe_port(f"{device},{baud}", wait_s=timeout_s)
    if connection is not None:
        connection.close()
        print(f"    vehicle at {baud} baud: {outcome}")
        return True
    print(f"    no vehicle at {baud} baud: {outcome}")
    return False
