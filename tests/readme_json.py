"""The README's JSON examples against real output.

``abbreviate`` turns a real JSON output into the README's example (every key, the first
element of each list, short numeric vectors whole, floats to 4 significant digits);
``shape_errors`` compares an example with a real output key by key and type by type.
``python tests/readme_json.py LOOPS_JSON GRASPS_JSON`` prints the two README blocks.
"""

import json
import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def abbreviate(obj):
    if isinstance(obj, dict):
        return {k: abbreviate(v) for k, v in obj.items()}
    if isinstance(obj, list):
        numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in obj)
        if obj and len(obj) <= 7 and numbers:
            return [abbreviate(x) for x in obj]
        return [abbreviate(obj[0])] if obj else []
    if isinstance(obj, float):
        return float(f"{obj:.4g}")
    return obj


def _kind(x) -> str:
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "bool"
    if isinstance(x, (int, float)):
        return "number"
    return type(x).__name__


def shape_errors(example, real, path="$") -> list[str]:
    """Where ``example`` (the README's) and ``real`` differ in keys or value types (null
    matches a number or a string: nullable fields; an empty list matches any list)."""
    ke, kr = _kind(example), _kind(real)
    if "null" in (ke, kr) and {ke, kr} <= {"null", "number", "str"}:
        return []
    if ke != kr:
        return [f"{path}: README has {ke}, the output has {kr}"]
    if ke == "dict":
        errors = [f"{path}.{k}: only in the README" for k in example.keys() - real.keys()]
        errors += [f"{path}.{k}: missing from the README" for k in real.keys() - example.keys()]
        for k in example.keys() & real.keys():
            errors += shape_errors(example[k], real[k], f"{path}.{k}")
        return errors
    if ke == "list" and example and real:
        return shape_errors(example[0], real[0], f"{path}[0]")
    return []


def readme_blocks() -> dict:
    """{"loops": obj, "grasps": obj}: the JSON blocks of the README's '### JSON' section."""
    text = README.read_text()
    section = text.split("### JSON", 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    blocks = re.findall(r"```json\n(.*?)```", section, re.S)
    return {"loops": json.loads(blocks[0]), "grasps": json.loads(blocks[1])}


def compact(obj, indent: int = 0, width: int = 96) -> str:
    """JSON text with every value that fits in ``width`` columns on one line."""
    one = json.dumps(obj)
    if len(one) + indent <= width or not isinstance(obj, (dict, list)) or not obj:
        return one
    pad = " " * (indent + 1)
    if isinstance(obj, list):
        return "[" + (",\n" + pad).join(compact(v, indent + 1, width) for v in obj) + "]"
    items = [f"{json.dumps(k)}: {compact(v, indent + 2 + len(json.dumps(k)), width)}" for k, v in obj.items()]
    return "{" + (",\n" + pad).join(items) + "}"


if __name__ == "__main__":
    for p in sys.argv[1:3]:
        print("```json")
        print(compact(abbreviate(json.loads(Path(p).read_text()))))
        print("```\n")
