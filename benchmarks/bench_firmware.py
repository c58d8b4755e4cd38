"""Firmware timing in MCU cycles, on the built ELF in simavr (lock-step, so the cycle counts do not
depend on this machine), plus simavr's speed here.

    python benchmarks/bench_firmware.py

Per message: cycles from the UART handing the firmware the frame's last byte (RXC0 rising for the
byte pair that holds the delimiter) to the first pin change and to the first byte of the answer in
UDR0 (with the transmitter idle), and the frame sizes on the wire at 250000 baud 8N1 (40 us per
byte; simavr 1.6 counts 11 bits, 44 us).  Results go into docs/firmware.md.
"""

import time

from mamr_cosim.hil import protocol as P
from mamr_cosim.hil.pil import F_CPU, LockstepMcu, avr_size, build

US = F_CPU / 1e6


def timed(mcu, msg, idle_us=5000):
    mcu.run_us(idle_us)                      # transmitter idle, nothing pending
    nf, npins, nrx = len(mcu.frames), len(mcu.pins), len(mcu.rx_cycles)
    wire = P.encode(msg)
    mcu.send(wire)
    mcu.run_us(len(wire) * 50 + 5000)
    last_rx = mcu.rx_cycles[-1]
    assert len(mcu.rx_cycles) > nrx
    pins = [p.cycle - last_rx for p in mcu.pins[npins:]]
    out = mcu.frames[nf:]
    reply = out[0].first - last_rx if out else None
    return len(wire), pins, reply, [len(f.data) for f in out]


def main():
    elf, harness = build()
    flash, ram = avr_size(elf)
    print(f"flash {flash} B of 32256; RAM (.data + .bss) {ram} B of 2048")
    with LockstepMcu(elf, harness, trace_rx=True) as mcu:
        mcu.run_us(1000)
        rows = [("HELLO", P.message(P.HELLO, 1, 0, version=1, period_us=10000, watchdog_us=0, lead_us=2000))]
        for k, (f, b) in enumerate([(7.5, 2), (-12.0, 1), (0.0, 3)]):
            rows.append((f"COMMAND F={f:g} brakes={b}", P.message(P.COMMAND, 2 + k, 0, F_d=f, brakes=b)))
        rows.append(("SET_POSE", P.message(P.SET_POSE, 6, 0, x=0.0, y=1.0, theta=0.5)))
        rows.append(("GET_COUNTERS", P.message(P.GET_COUNTERS, 7, 0)))
        print(f"{'message':28s} {'bytes':>5s} {'to pins [cycles]':>22s} {'to reply [cycles]':>18s}"
              "  reply bytes")
        for name, msg in rows:
            n, pins, reply, sizes = timed(mcu, msg)
            p = f"{pins[0]}..{pins[-1]}" if pins else "-"
            print(f"{name:28s} {n:5d} {p:>22s} {reply if reply is not None else '-':>18}  {sizes}")
        print(f"deepest stack {mcu.stack()} B; RAM + stack {ram + mcu.stack()} B of 2048")
    # simavr speed on this machine: 2 s of MCU time as fast as possible, firmware idle-looping
    with LockstepMcu(elf, harness) as mcu:
        t = time.perf_counter()
        mcu.run(2 * F_CPU)
        wall = time.perf_counter() - t
    print(f"simavr: 2 s of MCU time in {wall:.3f} s wall: {2 / wall:.1f} x real time "
          f"({2 * 16 / wall:.0f} MHz)")


if __name__ == "__main__":
    main()
