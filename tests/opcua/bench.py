"""What serving OPC UA costs the scan: `ecoscan run` of the rule controller against a
realtime `ecoscan sim` at 10 ms cycles, in three configurations, interleaved, several rounds:

    off          no --opcua
    on           --opcua 127.0.0.1:0, no client
    subscribed   --opcua, and an asyncua client subscribed to every variable at the scan's
                 rate (sampling 10 ms, publishing 50 ms)

Each run's execution time (wake-up to the end of the scan's write, p50 and p99) and wake-up
lateness come from its --report JSON, the CPU shares of its scan thread and of its `opcua`
thread from /proc (Linux); the script prints every run, then the median of each
configuration over the rounds and the subscribed/off ratio of the exec medians.

    python tests/opcua/bench.py --ecoscan target/release/ecoscan --rounds 3 --seconds 30

Run it with a Python that has asyncua 2.1.0 (see README, "OPC UA").
"""

import argparse
import asyncio
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

from asyncua import Client, ua

MAP = os.path.join(os.path.dirname(__file__), "..", "..", "io_map.toml")


async def subscribe_all(url, seconds_left):
    """Subscribe to every variable under Objects/ecoscan (not the properties) until the
    run ends; returns the number of variables and of notifications."""
    count = [0]

    class Handler:
        def datachange_notification(self, node, value, data):
            count[0] += 1

    async with Client(url=url, timeout=10) as client:
        ns = await client.get_namespace_index("urn:ecoscan:plc")
        root = await client.nodes.objects.get_child([f"{ns}:ecoscan"])
        variables = []
        stack = [root]
        while stack:
            node = stack.pop()
            for child in await node.get_children(refs=ua.ObjectIds.Organizes):
                if await child.read_node_class() == ua.NodeClass.Variable:
                    variables.append(child)
                else:
                    stack.append(child)
        sub = await client.create_subscription(
            ua.CreateSubscriptionParameters(RequestedPublishingInterval=50, RequestedLifetimeCount=1000,
                                            RequestedMaxKeepAliveCount=10, Priority=0),
            Handler())
        await sub.subscribe_data_change(variables, sampling_interval=10, queuesize=10)
        try:
            await asyncio.sleep(seconds_left)
        finally:
            await sub.delete()
    return len(variables), count[0]


CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_ticks(pid):
    """CPU ticks (user + system) of the run's scan thread (its main thread) and of its
    `opcua` thread, and the wall time (s) they were read at."""
    ticks = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/stat") as f:
            stat = f.read()
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        key = "scan" if tid == str(pid) else name
        ticks[key] = ticks.get(key, 0) + int(fields[11]) + int(fields[12])
    return ticks, None, time.monotonic()


def one_run(ecoscan, config, seconds, sim_addr, out):
    report = os.path.join(out, f"report-{config}.json")
    cmd = [ecoscan, "run", "--quiet", "--map", MAP, "--device", sim_addr, "--clock", "realtime",
           "--controller", "rule", "--duration", str(seconds), "--report", report]
    if config != "off":
        cmd += ["--opcua", "127.0.0.1:0"]
    run = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    extra = ""
    if config != "off":
        url = None
        for line in run.stderr:
            m = re.search(r"(opc\.tcp://\S+)", line)
            if m:
                url = m.group(1)
                break
        if url is None:
            raise RuntimeError("no endpoint URL from ecoscan run")
        before = cpu_ticks(run.pid)
        # Until shortly before the run ends.
        if config == "subscribed":
            variables, notes = asyncio.run(asyncio.wait_for(subscribe_all(url, seconds - 3), seconds + 30))
            extra = f", {variables} variables, {notes} notifications"
        else:
            time.sleep(seconds - 3)
        after = cpu_ticks(run.pid)
        wall = (after[2] - before[2])
        share = {k: (after[0].get(k, 0) - before[0].get(k, 0)) / CLK_TCK / wall for k in after[0]}
        extra = f" (CPU: scan thread {100 * share.get('scan', 0):.1f} %, opcua thread {100 * share.get('opcua', 0):.1f} %{extra})"
    run.communicate(timeout=seconds + 60)
    with open(report) as f:
        r = json.load(f)
    return r, extra


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--ecoscan", required=True, help="the ecoscan binary (a release build)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--seconds", type=int, default=30)
    a = p.parse_args()
    configs = ["off", "on", "subscribed"]
    results = {c: [] for c in configs}
    with tempfile.TemporaryDirectory() as out:
        sim = subprocess.Popen([a.ecoscan, "sim", "--bind", "127.0.0.1:0", "--exit-on-stdin-eof"],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            sim_addr = sim.stdout.readline().split()[1]
            for round_ in range(a.rounds):
                # Rotate the order so no configuration always runs first.
                for config in configs[round_ % 3:] + configs[:round_ % 3]:
                    r, extra = one_run(a.ecoscan, config, a.seconds, sim_addr, out)
                    e, l = r["exec_us"], r["lateness_us"]
                    results[config].append((e["p50"], e["p99"], l["p50"], l["p99"]))
                    print(f"round {round_ + 1} {config:10} exec p50 {e['p50']:7.1f} p99 {e['p99']:7.1f} us, "
                          f"lateness p50 {l['p50']:6.1f} p99 {l['p99']:7.1f} us, cycles {r['cycles']}, "
                          f"overruns {r['overruns']}{extra}", flush=True)
        finally:
            sim.kill()
    print("medians over the rounds:")
    med = {}
    for c in configs:
        cols = list(zip(*results[c]))
        med[c] = [statistics.median(col) for col in cols]
        print(f"  {c:10} exec p50 {med[c][0]:7.1f} p99 {med[c][1]:7.1f} us, "
              f"lateness p50 {med[c][2]:6.1f} p99 {med[c][3]:7.1f} us")
    for c in ["on", "subscribed"]:
        print(f"  {c}/off: exec p50 {med[c][0] / med['off'][0]:.3f}, p99 {med[c][1] / med['off'][1]:.3f}")


if __name__ == "__main__":
    sys.exit(main())
