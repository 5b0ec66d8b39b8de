"""A minimal TOML writer for resolved scenes (tables, arrays of tables, numbers, strings, lists)."""
import json


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(lines, prefix, data):
    for k, v in data.items():
        if v is None or isinstance(v, dict) or (isinstance(v, list) and v and isinstance(v[0], dict)):
            continue
        lines.append(f"{k} = {_value(v)}")
    for k, v in data.items():
        name = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            lines.append(f"\n[{name}]")
            _table(lines, name, v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append(f"\n[[{name}]]")
                _table(lines, name, item)


def dumps(data):
    """TOML text for a nested dict; keys whose value is None are left out (they mean 'not given')."""
    lines = []
    _table(lines, "", data)
    return "\n".join(lines).lstrip("\n") + "\n"
