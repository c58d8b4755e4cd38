"""The rig on one machine: loop jitter against a bare sleep loop, NatNet latency, parks under load.

1. **Jitter.** In one process, alternating blocks of ``--seconds`` each: a bare loop that
   sleeps to absolute deadlines ``T0 + k h``, and the adapter's real-time loop stepping the
   virtual robot (``virtual-robot --natnet``) with the pose from NatNet.  Period jitter is
   |T_k - h| between consecutive wake-ups (bare) or command sends (adapter).
2. **Command-to-pose latency** through the NatNet path: for each command, the time from
   its send until the first NatNet frame whose mid-exposure (the frame's receive time minus
   its transmit - mid-exposure stamps) is after the send arrives at the host.
3. **Parks under load.** ``--runs`` runs of ``mamr-cosim run exp1`` over the virtual robot
   with the default link settings while one CPU-bound process spins beside them: with the
   device's telemetry pose, and with the pose from NatNet (``--pose natnet://...``, default
   100 ms hold).  The virtual robot stands in for a microcontroller that has its own CPU, so
   it runs at a raised priority (``--robot-nice``, default -10 when allowed): on a loaded
   2-core machine an emulator at normal priority is itself starved for 200 ms at times (the
   host's frame log shows commands going out while nothing comes back), which the real
   Arduino never is.

    python benchmarks/bench_rig.py [--seconds 10] [--blocks 2] [--runs 10] [--skip-parks]

Prints the figures and one JSON line; not a test.
"""

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import tempfile
import time

from mamr_cosim.hil import SerialPlantUnit
from mamr_cosim.hil.adapter import percentile
from mamr_cosim.hil.natnet_pose import NatNetPose

CLI = [sys.executable, "-m", "mamr_cosim.cli"]


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


ROBOT_NICE = [0]


def _raise_priority():
    try:
        os.nice(ROBOT_NICE[0])
    except OSError:
        pass


def start_robot(*args):
    proc = subprocess.Popen([*CLI, "virtual-robot", *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, preexec_fn=_raise_priority)
    ready, _, _ = select.select([proc.stdout], [], [], 20)
    if not ready:
        proc.kill()
        raise SystemExit("virtual-robot printed no port path")
    return proc, proc.stdout.readline().strip()


def stop(proc):
    proc.terminate()
    try:
        proc.wait(5)
    except subprocess.TimeoutExpired:
        proc.kill()


def figures(values_s):
    v = [1e3 * x for x in values_s]
    return {"p50_ms": round(percentile(v, 50), 3), "p99_ms": round(percentile(v, 99), 3),
            "max_ms": round(max(v), 3), "n": len(v)}


def bare_loop(seconds, h):
    n = round(seconds / h)
    t0 = time.perf_counter()
    last, periods = None, []
    for k in range(1, n + 1):
        delay = t0 + k * h - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        now = time.perf_counter()
        if last is not None:
            periods.append(abs(now - last - h))
        last = now
    return periods


def rig_loop(port, natnet_port, seconds, h, tmp, lat_out):
    pose = NatNetPose(f"natnet://127.0.0.1:{natnet_port}?body=MAMR&timeout=0.5", clock=time.perf_counter)
    unit = SerialPlantUnit(port, log_path=os.path.join(tmp, "frames.log"), pose_source=pose)
    unit.start(0.0, {"period": h})
    frames = []                                     # (receive time, estimated mid-exposure time)
    freq = pose.client.info.clock_frequency

    def on_frame(frame, rx):
        lat = (frame.stamp_transmit - frame.stamp_camera_mid_exposure) / freq
        frames.append((rx, rx - lat))

    pose.client.on_frame = on_frame
    unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
    sends = []
    n = round(seconds / h)
    try:
        for k in range(n):
            unit.set_inputs([0.0, 1, 1])
            sends.append(time.perf_counter())
            unit.do_step(k * h, h)
            unit.get_outputs()
    finally:
        unit.stop()
    j = 0
    for t in sends:
        while j < len(frames) and frames[j][1] < t:
            j += 1
        if j < len(frames):
            lat_out.append(frames[j][0] - t)
    return [abs(p - h) for p in unit.periods], unit.link_stats()


def parks(runs, natnet, controller):
    out = []
    for _ in range(runs):
        port = free_udp_port()
        extra = ["--natnet", f"127.0.0.1:{port}"] if natnet else []
        proc, pty = start_robot(*extra)
        try:
            args = [*CLI, "run", "exp1", "--plant", pty, "--controller", controller, "--json",
                    "--out", tempfile.mkdtemp(prefix="bench_rig_")]
            if natnet:
                args += ["--pose", f"natnet://127.0.0.1:{port}?body=MAMR"]
            r = subprocess.run(args, capture_output=True, text=True, timeout=120)
        finally:
            stop(proc)
        if r.returncode == 0:
            s = json.loads(r.stdout.splitlines()[-1])
            out.append({"parked": s["parked"], "position_error_mm": round(1e3 * s["position_error"], 1),
                        "heading_error_deg": round(s["heading_error_deg"], 2),
                        "wall_s": round(s["wall_time"], 1), "deadline_misses": s.get("deadline_misses")})
        else:
            out.append({"parked": False, "error": r.stderr.strip()[-160:]})
        print("   ", out[-1], flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each jitter block [s]")
    ap.add_argument("--blocks", type=int, default=2, help="bare/adapter block pairs")
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--controller", default="model", help="controller of the exp1 runs (default model)")
    ap.add_argument("--skip-parks", action="store_true")
    ap.add_argument("--skip-jitter", action="store_true")
    ap.add_argument("--robot-nice", type=int, default=-10 if os.geteuid() == 0 else 0,
                    help="niceness increment of the virtual robot process (default -10 as root)")
    args = ap.parse_args(argv)
    ROBOT_NICE[0] = args.robot_nice
    h = 1.0 / args.rate
    result = {"load_before": round(os.getloadavg()[0], 2), "robot_nice": args.robot_nice}
    if not args.skip_jitter:
        jitter(args, h, result)
    if not args.skip_parks:
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            for natnet in (False, True):
                print(f"exp1 x {args.runs}, default link settings, one CPU-bound process beside, pose from "
                      f"{'NatNet' if natnet else 'telemetry'}:", flush=True)
                rs = parks(args.runs, natnet, args.controller)
                key = "parks_natnet" if natnet else "parks_telemetry"
                result[key] = {"parked": sum(r["parked"] for r in rs), "runs": len(rs), "runs_detail": rs}
                print(f"  parked {result[key]['parked']} of {len(rs)}", flush=True)
        finally:
            hog.kill()
            hog.wait()
    print(json.dumps(result))


def jitter(args, h, result):
    bare, rig, lat = [], [], []
    natnet_port = free_udp_port()
    proc, pty = start_robot("--natnet", f"127.0.0.1:{natnet_port}")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(args.blocks):
                bare += bare_loop(args.seconds, h)
                periods, stats = rig_loop(pty, natnet_port, args.seconds, h, tmp, lat)
                rig += periods
    finally:
        stop(proc)
    result["jitter_bare"] = figures(bare)
    result["jitter_adapter"] = figures(rig)
    diff = result["jitter_adapter"]["p99_ms"] - result["jitter_bare"]["p99_ms"]
    result["jitter_p99_difference_ms"] = round(diff, 3)
    result["command_to_pose"] = figures(lat)
    keys = ("rate_hz", "latency_p50_ms", "latency_p99_ms", "lost_frames", "pose_age_p50_ms",
            "pose_age_p99_ms")
    result["natnet"] = {k: stats["pose_source"][k] for k in keys}
    print(f"jitter at {args.rate:g} Hz, {args.blocks} x {args.seconds:g} s each, "
          f"load {result['load_before']}:")
    for name in ("bare", "adapter"):
        f = result[f"jitter_{name}"]
        print(f"  {name:8s} p50 {f['p50_ms']:.3f} ms, p99 {f['p99_ms']:.3f} ms, max {f['max_ms']:.3f} ms "
              f"({f['n']} periods)")
    f = result["command_to_pose"]
    print(f"command-to-pose latency through NatNet (120 Hz, 4 ms emulated Motive latency): "
          f"p50 {f['p50_ms']:.2f} ms, p99 {f['p99_ms']:.2f} ms, max {f['max_ms']:.2f} ms")


if __name__ == "__main__":
    main()
