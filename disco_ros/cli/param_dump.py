"""`disco param dump NODE`: a node's parameters as ROS 2 params-file YAML (like `ros2 param dump`):
``/node: {ros__parameters: {...}}``, dotted names nested (``filter.window`` -> ``filter: {window:}``)."""
from __future__ import annotations

HELP = "print a node's parameters as params-file YAML (loadable with --params-file)"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)


def _insert(tree: dict, name: str, value) -> None:
    """ros2 param dump's nesting of dotted names; a name that clashes stays flat."""
    *parents, leaf = name.split(".")
    node = tree
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            tree[name] = value
            return
        node = child
    if isinstance(node.get(leaf), dict):
        tree[name] = value
    else:
        node[leaf] = value


def main(args) -> int:
    import yaml

    from disco_ros.cli._introspect import cli_node, resolve
    from disco_ros.cli._params import call_param_service, python_value

    with cli_node("param_dump") as node:
        names = call_param_service(node, args.node_name, "list_parameters",
                                   lambda r: setattr(r, "depth", 0), args.timeout, "disco param dump")
        if names is None:
            return 1
        wanted = sorted(names.result.names)
        got = call_param_service(node, args.node_name, "get_parameters",
                                 lambda r: setattr(r, "names", wanted), args.timeout, "disco param dump")
        if got is None:
            return 1
    params: dict = {}
    for n, v in zip(wanted, got.values):
        _insert(params, n, python_value(v))
    print(yaml.safe_dump({resolve(args.node_name): {"ros__parameters": params}}, sort_keys=True), end="")
    return 0
