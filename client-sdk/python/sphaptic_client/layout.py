"""Prints the wire layout and constants this package mirrors, as JSON:

    python -m sphaptic_client.layout

`{"types": {name: {type_name, size, align, fields: {field: offset}}},
"constants": {proto path: value}}`; `tests/tests/e2e_python.rs` compares it
with the Rust types and constants of `proto`.
"""

import json

from . import wire

if __name__ == "__main__":
    print(json.dumps({"types": wire.layout(), "constants": wire.constants()}, indent=1, sort_keys=True))
