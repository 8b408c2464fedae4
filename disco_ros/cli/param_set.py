"""`disco param set NODE NAME VALUE`: set a parameter, VALUE read as YAML (like `ros2 param set`).

One convenience over ros2: an integer (or a list of numbers) given for a parameter declared as a
double (double array) is sent as a double (double array), so ``param set /n rate 5`` works."""
from __future__ import annotations

HELP = "set a parameter of a node (the value is read as YAML: 0.1, true, [1, 2], text)"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)
    p.add_argument("parameter_name")
    p.add_argument("value", help="YAML, e.g. 0.05, true, '[0.2, 0.8]', disco")


def _widen(value, declared: int):
    """The ParameterValue for a YAML value, ints widened to the declared double (array)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    if declared == ParameterType.PARAMETER_DOUBLE and type(value) is int:
        return ParameterValue(type=declared, double_value=float(value))
    if (declared == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list) and value
            and all(type(v) in (int, float) for v in value)):
        return ParameterValue(type=declared, double_array_value=[float(v) for v in value])
    return None


def main(args) -> int:
    import sys

    import yaml
    from rcl_interfaces.msg import Parameter
    from rclpy.parameter import get_parameter_value

    from disco_ros.cli._introspect import cli_node
    from disco_ros.cli._params import call_param_service

    try:
        value_msg = get_parameter_value(args.value)  # what ros2 param set does: YAML -> type
        value = yaml.safe_load(args.value)
    except yaml.YAMLError as e:
        print(f"disco param set: value {args.value!r} is not valid YAML: {e}", file=sys.stderr)
        return 2

    def fill_types(req):
        req.names = [args.parameter_name]

    with cli_node("param_set") as node:
        types = call_param_service(node, args.node_name, "get_parameter_types", fill_types,
                                   args.timeout, "disco param set")
        if types is None:
            return 1
        declared = int(types.types[0]) if types.types else 0  # 0: PARAMETER_NOT_SET
        value_msg = _widen(value, declared) or value_msg

        def fill(req):
            req.parameters = [Parameter(name=args.parameter_name, value=value_msg)]

        res = call_param_service(node, args.node_name, "set_parameters", fill, args.timeout,
                                 "disco param set")
    if res is None:
        return 1
    r = res.results[0]
    if not r.successful:
        reason = r.reason
        if declared == 0:  # rclpy's reason names no parameter ("undeclared parameter(s): []")
            reason += f"{'; ' if reason else ''}{args.parameter_name!r} is not declared on {args.node_name}"
        print("Setting parameter failed" + (f": {reason}" if reason else ""), file=sys.stderr)
        return 1
    print("Set parameter successful" + (f": {r.reason}" if r.reason else ""))
    return 0
