"""Which nodes a run has, under which names and namespaces, with which parameters and topics.

A one-follower scenario runs as ``/leader``, ``/follower`` and
``/controller`` (topics ``/leader/signals``, ``/follower/signals``,
``/controller/u``, ``/controller/diagnostics``).  A formation (issue #14)
runs the leader as ``/leader`` and every follower ``fN`` as two nodes in
its namespace, ``/fN/follower`` and ``/fN/controller``, whose topics are
``/fN/signals``, ``/fN/u``, ``/fN/diagnostics`` and, in sim mode,
``/fN/clock``.  A follower that tracks another follower ``fM`` has a
controller with ``leader_kind: follower`` and ``leader_ns: /fM``: it reads
``/fM/signals`` and ``/fM/u``.

Sim mode has one time source, the leader: every follower and controller
steps when the inputs of its sample have arrived, and the leader runs
ahead of the slowest follower's clock by at most its ``window``, so that
no member falls behind by more than the writers' history.

The layout is plain data (ROS-free): :mod:`refmrac_ros.cli.run` starts it
as processes (or in one container with ``--compose``) and watches it;
``refmrac-params`` writes its params file.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from refmrac_ros.config import Formation, Scenario, scenario_of
from refmrac_ros.names import CLOCK_TOPIC, join, sample_topics
from refmrac_ros.params import common_params, controller_params, follower_params, leader_params, params_for

#: Sim mode: a formation's followers publish their clock every this many samples (the leader paces on it).
FORMATION_CLOCK_EVERY = 10
#: Sim mode: samples the leader may run ahead of the slowest follower of a formation.
FORMATION_WINDOW = 100
#: Wall mode: controllers tick from this phase of the period, a chain's later ones after whom they track.
FIRST_PHASE, LAST_PHASE = 0.5, 0.9


@dataclass(frozen=True)
class NodeSpec:
    """One node of the run.

    ``key`` names it in statuses, logs and messages (``leader``, ``f2/follower``),
    ``role`` is its kind (the module that runs it).
    """

    key: str
    role: str
    name: str
    namespace: str = ""

    @property
    def fqn(self) -> str:
        """Fully qualified name, as the params file keys it (``/f2/follower``)."""
        return f"{self.namespace}/{self.name}"


@dataclass
class MemberLayout:
    """One follower: its name (``""`` in a one-follower run), whom it tracks, its two nodes and its topics."""

    name: str
    tracks: str
    scheme: str
    follower: str                 # status key of its follower node
    controller: str               # status key of its controller node
    topics: dict[str, str]
    clock_topic: str
    truth: bool = False           # the follower publishes <ns>/truth

    def own_topics(self) -> set[str]:
        """The topics this member's two nodes publish."""
        return {self.topics[k] for k in ("follower", "truth", "u", "diagnostics")} | {self.clock_topic}


@dataclass
class RunLayout:
    """The nodes, members and parameters of one run (see module docstring)."""

    nodes: list[NodeSpec]
    members: list[MemberLayout]
    params: dict                  # node key -> {"ros__parameters": {...}}
    leader_truth: bool = False
    formation: bool = False
    successors: dict[str, list[str]] = field(default_factory=dict)   # member -> members that track it

    def keys(self, role: str | None = None) -> list[str]:
        """The nodes' keys, of one ``role`` or all."""
        return [n.key for n in self.nodes if role is None or n.role == role]

    def member(self, name: str) -> MemberLayout:
        """The follower called ``name``."""
        return next(m for m in self.members if m.name == name)

    def add_params(self, role_or_key: str, values: dict) -> None:
        """Set ``values`` on every node of a role (``follower``) or on one node (``f2/follower``)."""
        for n in self.nodes:
            if role_or_key in (n.role, n.key):
                self.params[n.key]["ros__parameters"].update(values)

    def params_file(self) -> dict:
        """The params as a ``--params-file`` keys them: a node's name, or its fully qualified name in a namespace."""
        return {(n.fqn if n.namespace else n.name): self.params[n.key] for n in self.nodes}

    def expected_graph(self, clock: str, extra: int, recorders: int = 0) -> dict[str, tuple[int, int]]:
        """``{topic: (publishers, subscribers)}`` to wait for; ``extra`` more subscribers on every sample topic
        (the recorder and outside probes), ``recorders`` of them also on the clocks (which are volatile: a
        recorder that subscribed late would miss the first ticks).
        """
        lead = sample_topics()["leader"]
        direct = sum(1 for m in self.members if m.tracks == "leader")
        g = {lead: (1, direct + extra)}
        for m in self.members:
            t = m.topics
            succ = len(self.successors.get(m.name, []))
            g[t["follower"]] = (1, 1 + succ + extra)
            g[t["u"]] = (1, 1 + succ + extra)
            g[t["diagnostics"]] = (1, extra)
            if m.truth:
                g[t["truth"]] = (1, extra)
            if clock == "sim":
                # The leader paces on it; in a one-follower run the controller (use_sim_time) too.
                g[m.clock_topic] = (1, (1 if self.formation else 2) + recorders)
        if self.leader_truth:
            g[sample_topics()["leader_truth"]] = (1, extra)
        return g

    def published(self, status: dict[str, dict]) -> dict[str, int]:
        """Samples each node says it published, per topic (from the nodes' statuses)."""
        lead = status.get("leader", {})
        out = {sample_topics()["leader"]: int(lead.get("samples", 0))}
        n = int(lead.get("truth_published", 0))
        if n:
            out[sample_topics()["leader_truth"]] = n
        for m in self.members:
            f, c = status.get(m.follower, {}), status.get(m.controller, {})
            out[m.topics["follower"]] = int(f.get("published", f.get("samples", 0)))
            out[m.topics["u"]] = out[m.topics["diagnostics"]] = int(c.get("published", 0))
            for key, topic in (("truth_published", m.topics["truth"]), ("clock_published", m.clock_topic)):
                n = int(f.get(key, 0))
                if n:
                    out[topic] = n
        return out


def layout_of(cfg: Scenario | Formation, clock: str, record: bool = False, orchestrated: bool = True) -> RunLayout:
    """The run layout of a scenario or a formation.

    ``orchestrated``: every node waits for the orchestrator's start message (``wait_for_start``) and is stopped by it;
    without, each starts once its peers are matched (nodes started by hand).
    """
    lay = _formation_layout(cfg, clock) if isinstance(cfg, Formation) else _scenario_layout(cfg, clock)
    if record:
        lay.nodes.append(NodeSpec("recorder", "recorder", "recorder"))
        rec = dict(common_params(scenario_of(cfg), clock))
        if clock == "sim":      # logged in the run's sim time: the slowest of the followers' clocks
            rec.update(time_base="sim", clock_topics=[m.clock_topic for m in lay.members], use_sim_time=False)
        lay.params["recorder"] = {"ros__parameters": rec}
    if orchestrated:
        for p in lay.params.values():
            p["ros__parameters"].update(wait_for_start=True, orchestrated=True)
    return lay


def _scenario_layout(sc: Scenario, clock: str) -> RunLayout:
    names = ("leader", "follower", "controller")
    nodes = [NodeSpec(n, n, n) for n in names]
    t = sample_topics()
    member = MemberLayout("", "leader", sc.scheme, "follower", "controller", t, CLOCK_TOPIC,
                          truth=sc.noise.active or sc.disturbance_desc is not None)
    return RunLayout(nodes, [member], params_for(sc, clock, nodes=names), leader_truth=sc.leader_noise.active)


def _depths(fm: Formation) -> dict[str, int]:
    depth: dict[str, int] = {}
    for m in fm.members:                   # in the order of the links: whom it tracks comes first
        depth[m.name] = 1 if m.tracks == "leader" else depth[m.tracks] + 1
    return depth


def _formation_layout(fm: Formation, clock: str) -> RunLayout:
    lead_pair = fm.leader_pair
    nodes = [NodeSpec("leader", "leader", "leader")]
    members: list[MemberLayout] = []
    successors: dict[str, list[str]] = {}
    depth = _depths(fm)
    deepest = max(depth.values())
    params: dict = {}
    clocks = []
    for m in fm.members:
        ns = f"/{m.name}"
        t = sample_topics(follower_ns=ns, controller_ns=ns)
        clock_topic = join(ns, "clock")
        clocks.append(clock_topic)
        sc = m.pair
        lead_ns = "/leader" if m.tracks == "leader" else f"/{m.tracks}"
        if m.tracks != "leader":
            successors.setdefault(m.tracks, []).append(m.name)
        spaces = {"leader_ns": lead_ns, "follower_ns": ns, "controller_ns": ns}
        common = common_params(sc, clock) | spaces
        phase = FIRST_PHASE + (LAST_PHASE - FIRST_PHASE) * (depth[m.name] - 1) / max(1, deepest - 1)
        params[f"{m.name}/follower"] = {"ros__parameters": common | follower_params(sc) | {
            "publish_state": m.publish_state, "clock_topic": clock_topic, "clock_every": FORMATION_CLOCK_EVERY}}
        # No controller runs on sim time here: a formation has no /clock (each follower's is its own topic).
        params[f"{m.name}/controller"] = {"ros__parameters": common | controller_params(sc) | {
            "leader_kind": "leader" if m.tracks == "leader" else "follower", "phase": round(phase, 6),
            "use_sim_time": False}}
        nodes += [NodeSpec(f"{m.name}/follower", "follower", "follower", ns),
                  NodeSpec(f"{m.name}/controller", "controller", "controller", ns)]
        members.append(MemberLayout(m.name, m.tracks, sc.scheme, f"{m.name}/follower", f"{m.name}/controller", t,
                                    clock_topic, truth=sc.noise.active or sc.disturbance_desc is not None))
    params["leader"] = {"ros__parameters": common_params(lead_pair, clock) | leader_params(lead_pair) | {
        "pace_topics": clocks, "window": FORMATION_WINDOW}}
    return RunLayout(nodes, members, params, leader_truth=lead_pair.leader_noise.active, formation=True,
                     successors=successors)
