"""The six rcl_interfaces parameter services of a node, as rclpy's ParameterService serves them.

    ~/get_parameters            names -> ParameterValue per name (NOT_SET when undeclared)
    ~/get_parameter_types       names -> ParameterType per name
    ~/set_parameters            Parameter[] -> SetParametersResult per parameter
    ~/set_parameters_atomically Parameter[] -> one SetParametersResult (all or none)
    ~/list_parameters           prefixes, depth -> names and prefixes (rclpy's rule)
    ~/describe_parameters       names -> ParameterDescriptor per name

so `ros2 param list|get|set|describe` works against our Zenoh-backed nodes, and `disco param` is
the same client. Sets go through Node.set_parameters: the on-set callbacks can refuse them and a
value of another type than the declared one, or of a parameter declared read-only (descriptor
read_only=True: our nodes that read a parameter only at start declare it so), is refused with its
reason. /parameter_events is not published.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from . import _types
from ._common import InvalidParameterValueException, Parameter, ParameterNotDeclaredException, ParameterType

_FIELD = {
    ParameterType.PARAMETER_BOOL: "bool_value",
    ParameterType.PARAMETER_INTEGER: "integer_value",
    ParameterType.PARAMETER_DOUBLE: "double_value",
    ParameterType.PARAMETER_STRING: "string_value",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte_array_value",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
    ParameterType.PARAMETER_STRING_ARRAY: "string_array_value",
}
_ARRAY_DTYPE = {
    ParameterType.PARAMETER_BYTE_ARRAY: np.uint8,
    ParameterType.PARAMETER_BOOL_ARRAY: bool,
    ParameterType.PARAMETER_INTEGER_ARRAY: np.int64,
    ParameterType.PARAMETER_DOUBLE_ARRAY: np.float64,
}


def value_to_msg(value: Any) -> Any:
    """Python parameter value -> rcl_interfaces/msg/ParameterValue."""
    PV = _types.get_interface("rcl_interfaces/msg/ParameterValue")
    ptype = Parameter("_", value=value).type_
    msg = PV(type=int(ptype))
    if ptype in _ARRAY_DTYPE:
        setattr(msg, _FIELD[ptype], np.asarray(list(value), dtype=_ARRAY_DTYPE[ptype]))
    elif ptype == ParameterType.PARAMETER_STRING_ARRAY:
        msg.string_array_value = [str(v) for v in value]
    elif ptype != ParameterType.PARAMETER_NOT_SET:
        setattr(msg, _FIELD[ptype], value)
    return msg


def msg_to_value(msg: Any) -> Any:
    """rcl_interfaces/msg/ParameterValue -> Python value (None for NOT_SET)."""
    try:
        ptype = ParameterType(int(msg.type))
    except ValueError:
        raise InvalidParameterValueException(f"type: {msg.type} is not a ParameterType") from None
    if ptype == ParameterType.PARAMETER_NOT_SET:
        return None
    v = getattr(msg, _FIELD[ptype])
    if ptype == ParameterType.PARAMETER_BYTE_ARRAY:
        return bytes(np.asarray(v, dtype=np.uint8))
    if ptype in _ARRAY_DTYPE or ptype == ParameterType.PARAMETER_STRING_ARRAY:
        return [x.item() if hasattr(x, "item") else x for x in v]
    return v.item() if hasattr(v, "item") else v


def service_type(name: str) -> str:
    """Parameter service name -> its interface: "get_parameters" -> "rcl_interfaces/srv/GetParameters"."""
    return "rcl_interfaces/srv/" + "".join(w.capitalize() for w in name.split("_"))


def list_names(names: list[str], prefixes: list[str], depth: int) -> tuple[list[str], list[str]]:
    """rclpy's list_parameters rule: names under any prefix (all when none) within `depth`
    '.'-separated levels of it (0 = any depth); returns (names, their prefixes)."""
    out, pre = [], set()
    for n in sorted(names):
        if prefixes:
            ok = any(n == p or (n.startswith(p + ".") and (depth == 0 or n[len(p) + 1:].count(".") < depth))
                     for p in prefixes)
        else:
            ok = depth == 0 or n.count(".") < depth
        if ok:
            out.append(n)
            if "." in n:
                pre.add(n.rsplit(".", 1)[0])
    return out, sorted(pre)


class ParameterServices:
    """Serves a runtime Node's parameters on the six rcl_interfaces services (~/...)."""

    NAMES = ("get_parameters", "get_parameter_types", "set_parameters", "set_parameters_atomically",
             "list_parameters", "describe_parameters")

    def __init__(self, node: Any):
        self.node = node
        get = _types.get_interface
        self.Result = get("rcl_interfaces/msg/SetParametersResult")
        self.Descriptor = get("rcl_interfaces/msg/ParameterDescriptor")
        self.ListResult = get("rcl_interfaces/msg/ListParametersResult")
        for name in self.NAMES:
            node.create_service(get(service_type(name)), f"~/{name}", getattr(self, "_" + name))

    def _declared(self, name: str) -> Parameter | None:
        return self.node._parameters.get(name)

    def _get_parameters(self, req, res):
        res.values = [value_to_msg(p.value if (p := self._declared(n)) is not None else None) for n in req.names]
        return res

    def _get_parameter_types(self, req, res):
        res.types = np.asarray([int(p.type_) if (p := self._declared(n)) is not None else 0 for n in req.names],
                               dtype=np.uint8)
        return res

    def _to_params(self, msgs) -> list[Parameter]:
        return [Parameter(m.name, value=msg_to_value(m.value)) for m in msgs]

    def _set_one(self, p: Parameter):
        try:
            r = self.node.set_parameters([p])[0]
            return self.Result(successful=bool(r.successful), reason=str(r.reason))
        except (ParameterNotDeclaredException, InvalidParameterValueException) as e:
            return self.Result(successful=False, reason=str(e).strip("'\""))

    def _set_parameters(self, req, res):
        try:
            params = self._to_params(req.parameters)
        except InvalidParameterValueException as e:
            res.results = [self.Result(successful=False, reason=str(e)) for _ in req.parameters]
            return res
        res.results = [self._set_one(p) for p in params]
        return res

    def _set_parameters_atomically(self, req, res):
        try:
            params = self._to_params(req.parameters)
        except InvalidParameterValueException as e:
            res.result = self.Result(successful=False, reason=str(e))
            return res
        saved = dict(self.node._parameters)
        for p in params:
            r = self._set_one(p)
            if not r.successful:
                self.node._parameters.clear()
                self.node._parameters.update(saved)     # none of them, as the name promises
                res.result = self.Result(successful=False, reason=f"{p.name}: {r.reason}")
                return res
        res.result = self.Result(successful=True, reason="")
        return res

    def _list_parameters(self, req, res):
        names, prefixes = list_names(list(self.node._parameters), list(req.prefixes), int(req.depth))
        res.result = self.ListResult(names=names, prefixes=prefixes)
        return res

    def _describe_parameters(self, req, res):
        res.descriptors = [self.node.describe_parameter(n) if self._declared(n) is not None
                           else self.Descriptor(name=n, type=0) for n in req.names]
        return res
