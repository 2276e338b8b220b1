# The occ4d module's surface (issue 28 "Python on par"): every field of the C++ client::ServerStatus in
# status(), a docstring on every call, __version__ from the project, and type stubs that name
# every class, call and parameter the module has.
import ast
import os
import re

import numpy as np

import occ4d
from conftest import GRID, ROOT, car_step, cpp_struct_fields, signature_of, wait_fused

def test_status_has_every_field_of_the_cpp_status(server):
    pub = occ4d.FramePublisher(domain=server["domain"], timeout=30.0, source_id="api")
    pub.publish_forecast(stamp=10.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(24), car_step(28)])
    c = occ4d.Client(domain=server["domain"], timeout=20.0)
    wait_fused(c, 1)
    s = c.status()
    fields = cpp_struct_fields("ServerStatus")
    assert len(fields) >= 23 and fields[0] == "version" and "planning_running" in fields, fields
    python_name = {"newest_T_world_ego": "T_world_ego"}
    missing = [f for f in fields if python_name.get(f, f) not in s]
    assert not missing, "status() lacks C++ client::ServerStatus fields %s" % missing
    layer_fields = cpp_struct_fields("LayerInfo")
    assert layer_fields == ["key", "t", "voxels", "coverages"]
    assert s["layers"] and all(set(layer_fields) <= set(l) for l in s["layers"])
    for k in ("requests_refused", "planning_queued", "cancelled_queued", "forecast_ms_last"):
        assert isinstance(s[k], (int, float)), k


CLASSES = (occ4d.Client, occ4d.FramePublisher, occ4d.CancelToken)


def public_calls():
    """(class name or None for the module, name, member) of every public call and property."""
    for cls in CLASSES:
        for name, member in vars(cls).items():
            if name == "__init__" or not name.startswith("_"):
                yield cls.__name__, name, getattr(cls, name)
    for name in dir(occ4d):
        if not name.startswith("_") and callable(getattr(occ4d, name)) and not isinstance(getattr(occ4d, name), type):
            yield None, name, getattr(occ4d, name)


def test_the_bound_classes_are_all_listed():
    bound = {n for n in dir(occ4d) if isinstance(getattr(occ4d, n), type) and not issubclass(getattr(occ4d, n), (Exception, list))}
    assert bound == {c.__name__ for c in CLASSES}


def test_every_call_has_a_docstring():
    undocumented = []
    for cls, name, member in public_calls():
        doc = (member.__doc__ or "").strip()
        # pybind11 puts the signature first; a call without a docstring has nothing after it.
        lines = doc.split("\n")
        text = "\n".join(lines[1:]).strip() if lines and lines[0].startswith(name + "(") else doc
        if len(text) < 20:
            undocumented.append("%s.%s" % (cls or "occ4d", name))
    assert not undocumented, undocumented
    assert len(occ4d.Client.rollout.__doc__) > 200


def test_version_is_the_projects():
    text = open(os.path.join(ROOT, "CMakeLists.txt")).read()
    assert occ4d.__version__ == re.search(r"project\(occ4d VERSION ([0-9.]+)", text).group(1)


def test_stubs_match_the_module():
    stub_path = os.path.join(os.path.dirname(occ4d.__file__), "occ4d.pyi")
    assert os.path.exists(stub_path), "no occ4d.pyi beside the module"
    tree = ast.parse(open(stub_path).read())
    stub_classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    stub_names = set(stub_classes)
    stub_functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    stub_names |= set(stub_functions)
    for n in tree.body:
        if isinstance(n, ast.AnnAssign):
            stub_names.add(n.target.id)
    module_names = {n for n in dir(occ4d) if not n.startswith("__") or n == "__version__"}
    assert module_names <= stub_names, "not in occ4d.pyi: %s" % sorted(module_names - stub_names)
    for cls, name, member in public_calls():
        stub_fns = stub_functions if cls is None else {f.name: f for f in stub_classes[cls].body if isinstance(f, ast.FunctionDef)}
        assert name in stub_fns, "occ4d.pyi lacks %s.%s" % (cls or "occ4d", name)
        if isinstance(member, property):
            continue
        fn = stub_fns[name]
        stub_args = [a.arg for a in fn.args.args[0 if cls is None else 1:]]
        stub_defaults = [None] * (len(stub_args) - len(fn.args.defaults)) + [ast.literal_eval(d) for d in fn.args.defaults]
        module_sig = signature_of(member, method=cls is not None)
        assert stub_args == [p for p, _ in module_sig], "%s.%s: stub %s, module %s" % (cls, name, stub_args, module_sig)
        for (p, d), sd in zip(module_sig, stub_defaults):
            if d is not None:
                assert ast.literal_eval(d) == sd, "%s.%s(%s): default %s in the module, %s in the stub" % (cls, name, p, d, sd)
