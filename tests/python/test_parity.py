# Python on par with the C++ client (issue 28): every public call of client::Client, ExportClient
# and FramePublisher, read from their headers, has a Python counterpart taking every option the
# C++ call takes (its parameters, and the fields of its option structs: Options, QueryTime,
# EgoInput, PlanRequest, ExportOptions, RenderOptions, ForecastFrame, ObservedFrame); every Python
# call is exercised by a test here; and Options.builtin_config reaches Cyclone DDS. A new C++ call
# or option fails this test until Python has it (or the tables below say why not). Domain 160.
import os
import re
import subprocess
import sys

import occ4d
from conftest import CLIENT_HEADERS, cpp_struct_members, signature_of

# C++ call (class, method, type of its first parameter: tells FramePublisher's two publish
# overloads apart) -> the Python (class, call) that makes it. Constructors are named by class.
CALLS = {
    ("Client", "Client", "Options"): ("Client", "__init__"),
    ("Client", "id", None): ("Client", "id"),  # a read-only property
    ("Client", "status", None): ("Client", "status"),
    ("Client", "occupancy", "vector"): ("Client", "occupancy"),
    ("Client", "box", "Vector3d"): ("Client", "box"),
    ("Client", "flow", "vector"): ("Client", "flow"),
    ("Client", "plan", "PlanRequest"): ("Client", "plan"),
    ("Client", "check", "vector"): ("Client", "check"),
    ("Client", "rollout", "EgoInput"): ("Client", "rollout"),
    # Python's Client holds an ExportClient as well (made at its first export or render), so a
    # script joins the domain once and has every call on one object.
    ("ExportClient", "ExportClient", "Options"): ("Client", "__init__"),
    ("ExportClient", "exportLayers", "ExportOptions"): ("Client", "export"),
    ("ExportClient", "streamLayers", "ExportOptions"): ("Client", "export"),  # export(stream=True)
    ("ExportClient", "render", "RenderOptions"): ("Client", "render"),
    ("ExportClient", "renderImage", "RenderOptions"): ("Client", "render_image"),
    ("FramePublisher", "FramePublisher", "Options"): ("FramePublisher", "__init__"),
    ("FramePublisher", "waitForServer", "milliseconds"): ("FramePublisher", "wait_for_server"),
    ("FramePublisher", "publish", "ForecastFrame"): ("FramePublisher", "publish_forecast"),
    ("FramePublisher", "publish", "ObservedFrame"): ("FramePublisher", "publish_observation"),
    ("FramePublisher", "verdict", "string"): ("FramePublisher", "verdict"),
    ("FramePublisher", "verdicts", None): ("FramePublisher", "verdicts"),
}
# C++ parameter or field name -> Python parameter name, where Python says it otherwise.
RENAMED = {
    "domain_id": "domain",
    "points_in_ego": "ego",  # QueryTime
    "ego_frame": "ego",  # ExportOptions
    "follow_dt": "follow",
    "horizon_steps": "horizon",
    "keys": "layers",  # export and render take layer keys; `layers` as the CLI's --layers
    "occupancy": "arrays",  # ObservedFrame.occupancy: the observation's arrays
    "seq": "sequence",
}
# (C++ call, C++ option) taken by other Python calls than the call's counterpart: [(class, call,
# parameter)].
ELSEWHERE = {
    # ExportClient's per-call timeout is each export and render call's `timeout`.
    (("ExportClient", "ExportClient", "Options"), "call_timeout"): [
        ("Client", "export", "timeout"), ("Client", "render", "timeout"), ("Client", "render_image", "timeout")],
    # A Python FramePublisher sends every frame as its source_id.
    (("FramePublisher", "publish", "ForecastFrame"), "source_id"): [("FramePublisher", "__init__", "source_id")],
    (("FramePublisher", "publish", "ObservedFrame"), "source_id"): [("FramePublisher", "__init__", "source_id")],
    (("FramePublisher", "verdict", "string"), "source_id"): [("FramePublisher", "__init__", "source_id")],
}
# (C++ call, C++ option) Python does not take, and why.
NOT_TAKEN = {
    # A publisher reads no replies: Options.client_id names a reply partition nothing reads
    # (client/src/publisher.cpp), so Python's FramePublisher has no client_id.
    (("FramePublisher", "FramePublisher", "Options"), "client_id"),
    # steps[j] is the j-th list element: ForecastStep.j is its index (the server wants 0, 1, ...).
}
# Parameters whose type is an option struct: its fields are the options.
OPTION_STRUCTS = {"Options", "QueryTime", "EgoInput", "PlanRequest", "ExportOptions", "RenderOptions",
                  "ForecastFrame", "ObservedFrame"}


def split_top_level(text, sep=","):
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "(<{["
        depth -= ch in ")>}]"
        if ch == sep and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return [p.strip() for p in parts + [cur] if p.strip()]


def base_type(decl_type):
    """'const std::vector<Eigen::Vector3d>&' -> 'vector'; 'const occ4d::ForecastFrame&' -> 'ForecastFrame'."""
    t = re.sub(r"\b(const|struct)\b|[&*]", "", decl_type).strip()
    return re.sub(r"<.*", "", t).split("::")[-1]


def cpp_public_calls(header, cls):
    """[(method, [(type, name), ...])] of the public section of `class cls` in `header`."""
    text = open(os.path.join(CLIENT_HEADERS, header)).read()
    body = re.search(r"\nclass %s \{\n(.*?)\n\};" % cls, text, re.S).group(1)
    body = re.sub(r"//[^\n]*", "", body).split(" private:")[0].replace("public:", "")
    calls = []
    for stmt in split_top_level(" ".join(body.split()), ";"):
        if "(" not in stmt or "= delete" in stmt or "operator" in stmt or stmt.startswith("~"):
            continue
        head, params = stmt[:stmt.index("(")], stmt[stmt.index("(") + 1:stmt.rindex(")")]
        name = head.split()[-1]
        if name.startswith("~"):
            continue
        typed = []
        for p in split_top_level(params):
            decl = split_top_level(p, "=")[0]
            typed.append((decl[:decl.rindex(" ")], decl.split()[-1].lstrip("&*")))
        calls.append((name, typed))
    return calls


def cpp_calls():
    for header, cls in (("client.hpp", "Client"), ("export.hpp", "ExportClient"), ("publisher.hpp", "FramePublisher")):
        for name, params in cpp_public_calls(header, cls):
            yield (cls, name, base_type(params[0][0]) if params else None), params


def options_of(params):
    """The parameters' option names, option structs expanded to their fields (recursively)."""
    for decl_type, name in params:
        t = base_type(decl_type)
        if t in OPTION_STRUCTS:
            yield from options_of(cpp_struct_members(t))
        else:
            yield name


def python_params(cls, call):
    member = getattr(getattr(occ4d, cls), call)
    return [] if isinstance(member, property) else [p for p, _ in signature_of(member)]


def test_the_header_parser_reads_the_calls():
    calls = dict(cpp_calls())
    assert len(calls) >= 18, sorted(calls)
    assert [n for _, n in calls[("Client", "check", "vector")]] == ["trajectories", "ego", "cancel"]
    assert list(options_of(calls[("Client", "plan", "PlanRequest")])) == [
        "speed", "curvature", "length", "width", "command", "horizon_steps", "weights", "top_k", "cancel"]


def test_every_cpp_call_has_a_python_counterpart_with_its_options():
    problems = []
    for key, params in cpp_calls():
        if key not in CALLS:
            problems.append("%s::%s(%s...) has no Python counterpart in CALLS" % key)
            continue
        cls, call = CALLS[key]
        if not hasattr(getattr(occ4d, cls), call):
            problems.append("occ4d.%s has no %s (for C++ %s::%s)" % (cls, call, key[0], key[1]))
            continue
        for option in options_of(params):
            if (key, option) in NOT_TAKEN:
                continue
            targets = ELSEWHERE.get((key, option), [(cls, call, RENAMED.get(option, option))])
            for t_cls, t_call, t_param in targets:
                if t_param not in python_params(t_cls, t_call):
                    problems.append("occ4d.%s.%s lacks %s (C++ %s::%s option %s)" % (
                        t_cls, t_call, t_param, key[0], key[1], option))
    assert not problems, "\n".join(problems)
    stale = [k for k in CALLS if k not in dict(cpp_calls())]
    assert not stale, "CALLS names C++ calls that are gone: %s" % stale


def test_every_python_call_is_exercised_by_a_test():
    here = os.path.dirname(os.path.abspath(__file__))
    tests = "".join(open(os.path.join(here, f)).read() for f in os.listdir(here)
                    if f.startswith("test_") and f.endswith(".py") and f not in ("test_parity.py", "test_api.py"))
    unused = []
    for cls in (occ4d.Client, occ4d.FramePublisher, occ4d.CancelToken):
        for name in vars(cls):
            if not name.startswith("_") and not re.search(r"\.%s\b" % name, tests):
                unused.append("%s.%s" % (cls.__name__, name))
    for name in dir(occ4d):
        function = callable(getattr(occ4d, name)) and not isinstance(getattr(occ4d, name), type)
        if not name.startswith("_") and function and not re.search(r"\b%s\b" % name, tests):
            unused.append(name)
    assert not unused, "no test calls %s" % unused


# Run in a process of its own: the sockets it holds are then only those of the participant.
BUILTIN_CONFIG_SCRIPT = r"""
import os, sys, threading, time
import occ4d

DOMAIN = 160
SPDP_MULTICAST_PORT = 7400 + 250 * DOMAIN  # RTPS: discovery multicast, domain d, offset 0

def bound_ports():
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink("/proc/self/fd/" + fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    ports = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        for line in open(table).readlines()[1:]:
            f = line.split()
            if f[9] in inodes:
                ports.add(int(f[1].split(":")[1], 16))
    return ports

which, builtin = sys.argv[1], sys.argv[2] == "1"
if which == "publisher":
    pub = occ4d.FramePublisher(domain=DOMAIN, timeout=1.0, builtin_config=builtin)
    print(SPDP_MULTICAST_PORT in bound_ports())
else:  # no server on this domain: the constructor waits, holding its participant meanwhile
    seen = []
    def connect():
        try:
            occ4d.Client(domain=DOMAIN, timeout=1.0, connect_timeout=30.0, builtin_config=builtin)
        except occ4d.NoServerError:
            pass
    t = threading.Thread(target=connect)
    t.start()
    deadline = time.monotonic() + 30
    # The participant's sockets are bound once it exists: wait for any in the domain's port range.
    while t.is_alive() and time.monotonic() < deadline:
        ports = bound_ports()
        if any(SPDP_MULTICAST_PORT <= p < SPDP_MULTICAST_PORT + 250 for p in ports) or len(ports) >= 2:
            seen.append(SPDP_MULTICAST_PORT in ports)
            break
        time.sleep(0.01)
    print(seen[0] if seen else "no participant seen")
    os._exit(0)  # not waiting out the connect timeout
"""


def test_builtin_config_reaches_cyclone_dds():
    # occ4d's built-in config (the default) turns multicast off; Cyclone's own default listens on
    # the multicast discovery port. CYCLONEDDS_URI would override both: unset here.
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}

    def multicast_port_bound(which, builtin):
        run = subprocess.run([sys.executable, "-c", BUILTIN_CONFIG_SCRIPT, which, "1" if builtin else "0"],
                             capture_output=True, text=True, timeout=120, env=env)
        assert run.returncode == 0, run.stdout + run.stderr
        return run.stdout.strip().splitlines()[-1]

    for which in ("publisher", "client"):
        assert multicast_port_bound(which, True) == "False", which
        assert multicast_port_bound(which, False) == "True", which
