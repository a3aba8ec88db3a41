#!/usr/bin/env python3
"""An independent Modbus peer for the dac process's tests: pymodbus serving the DAC module's
register map of docs/protocols/dac.md (not the project's code), over TCP or RTU.

Every write it receives is printed on stdout as one JSON line, stamped with the monotonic
clock, so a test checks the registers from the peer's side:
    {"t": 12.345, "fc": 16, "address": 0, "values": [0, 0, 1234, ...]}
Input registers hold the values given with --ai CH=VOLTS and --supply VOLTS; discrete inputs
DI0..DI15 the bits given with --di BITS (default 1: DI0 set, a kill switch plugged in as
config/vehicle.conf wires it).

    modbus_peer.py --tcp PORT [--ai 13=0.812] [--supply 33] [--di 0x3]
    modbus_peer.py --rtu DEVICE --baud 115200
"""
import argparse
import asyncio
import functools
import json
import sys
import time

from pymodbus.server import StartAsyncSerialServer, StartAsyncTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice
from pymodbus import FramerType

N_OUTPUTS, N_INPUTS, N_COILS = 8, 16, 8
SUPPLY_REGISTER = 16


def counts(volts, per_count):
    return int(round(volts / per_count)) & 0xFFFF


async def on_access(fc, start, address, count, current, set_values):
    # Writes: 5 (single coil), 6 (single register), 15 (coils), 16 (registers).
    if set_values is not None:
        line = {'t': time.monotonic(), 'fc': fc, 'address': address,
                'values': [int(v) for v in set_values]}
        sys.stdout.write(json.dumps(line) + '\n')
        sys.stdout.flush()
    return None


def device(slave, inputs, supply, discrete):
    ir = [0] * (N_INPUTS + 1)
    for ch, volts in inputs.items():
        ir[ch] = counts(volts, 0.001)
    ir[SUPPLY_REGISTER] = counts(supply, 0.01)
    return SimDevice(
        id=slave,
        simdata=(
            [SimData(0, count=N_COILS, values=False, datatype=DataType.BITS)],
            [SimData(0, values=[bool((discrete >> i) & 1) for i in range(16)], datatype=DataType.BITS)],
            [SimData(0, count=N_OUTPUTS, values=0, datatype=DataType.REGISTERS)],
            [SimData(0, values=ir, datatype=DataType.REGISTERS)],
        ),
        action=on_access,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--tcp', type=int)
    ap.add_argument('--rtu')
    ap.add_argument('--baud', type=int, default=115200)
    ap.add_argument('--slave', type=int, default=1)
    ap.add_argument('--ai', action='append', default=[])
    ap.add_argument('--supply', type=float, default=33.0)
    ap.add_argument('--di', type=lambda s: int(s, 0), default=1)
    a = ap.parse_args()
    inputs = {int(k): float(v) for k, v in (s.split('=') for s in a.ai)}
    dev = device(a.slave, inputs, a.supply, a.di)
    sys.stdout.write(json.dumps({'t': time.monotonic(), 'ready': True}) + '\n')
    sys.stdout.flush()
    if a.tcp:
        asyncio.run(StartAsyncTcpServer(dev, address=('127.0.0.1', a.tcp)))
    else:
        asyncio.run(StartAsyncSerialServer(dev, port=a.rtu, baudrate=a.baud, framer=FramerType.RTU))


if __name__ == '__main__':
    main()
