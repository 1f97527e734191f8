"""A third-party OPC UA client (Python asyncua) against `ecoscan run --opcua`.

Run by tests/opcua_client.rs, which starts the simulator and the run, passes the endpoint
URL and the map's signals (JSON: name, device, table, description, unit, range, access;
unit "" and range null where the server must show none),
and kills and restarts the simulator when this script asks on stdout:

    KILL      -> the test kills the simulator, then writes "killed" to our stdin
    RESTART   -> the test starts a simulator on the same port, then writes "restarted"

Checks, each bounded in time (asyncio.wait_for): the address space (every signal where the
map puts it, its description, EngineeringUnits and EURange where the map gives them), a read
of every signal (Good, source timestamp within a few seconds of now), a subscription at the
scan's rate (values change, faster than every 100 ms), a refused write that changes nothing,
and comm loss: the statuses turn Uncertain/BadCommunicationError, then Good again after the
reconnect. Prints one line per check and a closing "opcua check: N passed, M failed";
exits 1 on any failure.
"""

import argparse
import asyncio
import datetime
import json
import sys

from asyncua import Client, ua

NAMESPACE = "urn:ecoscan:plc"
# A source timestamp this far from now is not the time of the read.
TIMESTAMP_SLACK_S = 5.0
# Bounds of the waits (s).
CONNECT_S = 30.0
LOSS_S = 30.0
RECONNECT_S = 60.0

results = []


def check(name, ok, detail=""):
    results.append(ok)
    print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail else ''}", flush=True)
    return ok


async def ask(word, reply):
    """Tell the test `word`; wait (bounded) for its `reply` on stdin."""
    print(word, flush=True)
    loop = asyncio.get_running_loop()
    line = await asyncio.wait_for(loop.run_in_executor(None, sys.stdin.readline), 120)
    if line.strip() != reply:
        raise RuntimeError(f"expected {reply!r} from the test, got {line!r}")


class Changes:
    """Data change notifications per node."""

    def __init__(self):
        self.seen = {}

    def datachange_notification(self, node, value, data):
        status = data.monitored_item.Value.StatusCode.name
        self.seen.setdefault(node.nodeid, []).append((value, status))


async def statuses(nodes):
    values = await asyncio.gather(*(n.read_data_value(raise_on_bad_status=False) for n in nodes))
    return [v.StatusCode.name for v in values], values


async def wait_until(nodes, predicate, limit_s):
    """Poll (every 50 ms) until predicate(statuses) or the limit; the last statuses."""
    deadline = asyncio.get_running_loop().time() + limit_s
    while True:
        names, _ = await statuses(nodes)
        if predicate(names) or asyncio.get_running_loop().time() > deadline:
            return names
        await asyncio.sleep(0.05)


async def main(url, signals, scan_ms):
    async with Client(url=url, timeout=10) as client:
        ns = await client.get_namespace_index(NAMESPACE)
        root = await client.nodes.objects.get_child([f"{ns}:ecoscan"])

        # 1. Address space: every signal under Devices/<device>/<table>/.
        nodes = []
        wrong = []
        for s in signals:
            path = [f"{ns}:Devices", f"{ns}:{s['device']}", f"{ns}:{s['table']}", f"{ns}:{s['name']}"]
            try:
                node = await root.get_child(path)
            except ua.UaStatusCodeError as e:
                wrong.append(f"{s['name']}: not found ({type(e).__name__})")
                continue
            nodes.append((s, node))
            description = (await node.read_description()).Text or ""
            if description != s["description"]:
                wrong.append(f"{s['name']}: description {description!r}")
            props = {(await p.read_browse_name()).Name: p for p in await node.get_properties()}
            unit = None
            if "EngineeringUnits" in props:
                unit = (await props["EngineeringUnits"].read_value()).DisplayName.Text
            if unit != (s["unit"] or None):
                wrong.append(f"{s['name']}: unit {unit!r}")
            eu_range = None
            if "EURange" in props:
                r = await props["EURange"].read_value()
                eu_range = [r.Low, r.High]
            if eu_range != s["range"]:
                wrong.append(f"{s['name']}: EURange {eu_range}")
        check("address space: every map signal with its description, unit and range",
              not wrong, "; ".join(wrong) if wrong else f"{len(nodes)} signals")
        all_nodes = [n for _, n in nodes]
        inputs = [n for s, n in nodes if s["access"] == "read"]
        scans = await root.get_child([f"{ns}:ScanStatistics", f"{ns}:scans"])
        link = await root.get_child([f"{ns}:Devices", f"{ns}:{signals[0]['device']}", f"{ns}:link_up"])

        # 2. Read every signal: Good, with the time of its read.
        names = await wait_until(all_nodes, lambda st: all(x == "Good" for x in st), CONNECT_S)
        _, values = await statuses(all_nodes)
        now = datetime.datetime.now(datetime.timezone.utc)
        ages = [abs((now - v.SourceTimestamp.replace(tzinfo=datetime.timezone.utc)).total_seconds())
                for v in values if v.SourceTimestamp is not None]
        bad = [s["name"] for (s, _), st in zip(nodes, names) if st != "Good"]
        check("read: every signal Good", not bad, f"not good: {bad}" if bad else f"{len(names)} signals")
        check("read: source timestamps within a few seconds of now",
              len(ages) == len(values) and max(ages) < TIMESTAMP_SLACK_S,
              f"{len(ages)} of {len(values)} stamped, largest age {max(ages, default=float('nan')):.3f} s")

        # 3. Subscription at the scan's rate.
        handler = Changes()
        sub = await client.create_subscription(
            ua.CreateSubscriptionParameters(RequestedPublishingInterval=max(scan_ms, 50),
                                            RequestedLifetimeCount=1000,
                                            RequestedMaxKeepAliveCount=10, Priority=0),
            handler)
        # Trigger StatusValue asked for explicitly: async-opcua 0.19 compares only the
        # value for a monitored item without a filter, so a status change with the value
        # unchanged (a comm loss) would not be notified.
        status_value = ua.DataChangeFilter(Trigger=ua.DataChangeTrigger.StatusValue)
        await sub._subscribe(all_nodes + [scans, link], ua.AttributeIds.Value, mfilter=status_value,
                             queuesize=10, sampling_interval=scan_ms)
        window_s = 3.0
        await asyncio.sleep(window_s)
        counted = handler.seen.get(scans.nodeid, [])
        increasing = all(b[0] > a[0] for a, b in zip(counted, counted[1:]))
        # Faster than every 100 ms (the stack's own sampling floor): the scan's rate.
        check("subscription: the scan counter changes at the scan's rate",
              len(counted) > window_s * 1000 / 100 and increasing,
              f"{len(counted)} notifications in {window_s} s, increasing {increasing}")
        changing = [s["name"] for s, n in nodes if len({v for v, _ in handler.seen.get(n.nodeid, [])}) > 1]
        check("subscription: signals' values change", len(changing) >= 3, f"{len(changing)} changed: {changing[:6]}")

        # 4. A write is refused, and the output keeps what the controller commands.
        target_spec, target = next((s, n) for s, n in nodes if s["name"] == "belt_conveyor_speed_setpoint")
        written = 1234.5
        try:
            await target.write_value(ua.DataValue(ua.Variant(written, ua.VariantType.Double)))
            check("write refused", False, "the write was accepted")
        except ua.UaStatusCodeError as e:
            name = type(e).__name__
            check("write refused", name in ("BadUserAccessDenied", "BadNotWritable"), name)
        seen = []
        for _ in range(10):
            seen.append((await target.read_data_value(raise_on_bad_status=False)).Value.Value)
            await asyncio.sleep(0.05)
        check("write changed nothing", written not in seen, f"{target_spec['name']} read {sorted(set(seen))}")

        # 5. Comm loss: the simulator is killed.
        handler.seen.clear()
        await ask("KILL", "killed")
        names = await wait_until(inputs, lambda st: all(x == "BadCommunicationError" for x in st), LOSS_S)
        lost = [x for x in names if x != "BadCommunicationError"]
        check("comm loss: every input BadCommunicationError", not lost, f"others: {sorted(set(lost))}" if lost else "")
        # Notifications come a publishing interval after the change, reads at once: wait
        # (bounded) for them too.
        bad_statuses = {"UncertainLastUsableValue", "BadCommunicationError"}
        deadline = asyncio.get_running_loop().time() + LOSS_S
        while True:
            during = {st for n in inputs for _, st in handler.seen.get(n.nodeid, [])}
            if during & bad_statuses or asyncio.get_running_loop().time() > deadline:
                break
            await asyncio.sleep(0.05)
        check("comm loss: the subscription saw the statuses turn bad",
              bool(during & bad_statuses), f"{sorted(during)}")
        link_up = await link.read_data_value(raise_on_bad_status=False)
        check("comm loss: link_up false", link_up.Value.Value is False, f"{link_up.Value.Value} {link_up.StatusCode.name}")

        # 6. The simulator restarts on the same port: Good again after the reconnect.
        await ask("RESTART", "restarted")
        names = await wait_until(all_nodes, lambda st: all(x == "Good" for x in st), RECONNECT_S)
        bad = [s["name"] for (s, _), st in zip(nodes, names) if st != "Good"]
        check("reconnect: every signal Good again", not bad, f"not good: {bad}" if bad else "")
        link_up = await link.read_data_value(raise_on_bad_status=False)
        check("reconnect: link_up true", link_up.Value.Value is True, f"{link_up.Value.Value}")
        await sub.delete()


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--url", required=True)
    parser.add_argument("--signals", required=True, help="JSON file of the map's signals")
    parser.add_argument("--scan-ms", type=float, default=10.0)
    args = parser.parse_args()
    with open(args.signals) as f:
        signals = json.load(f)
    try:
        asyncio.run(asyncio.wait_for(main(args.url, signals, args.scan_ms), 300))
    except Exception as e:  # any error is a failed check, with its reason
        check("ran to the end", False, f"{type(e).__name__}: {e}")
    passed = sum(results)
    print(f"opcua check: {passed} passed, {len(results) - passed} failed", flush=True)
    sys.exit(0 if results and all(results) else 1)
