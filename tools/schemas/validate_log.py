"""Validates every message of an invigorate episode log (MCAP) against the JSON Schema its channel
carries, with the reference implementation of JSON Schema validation (PyPI `jsonschema`), so the
schemas written by firmware-host/src/appliance/record.rs are checked by something that is not us.

    pip install jsonschema mcap
    python3 tools/schemas/validate_log.py out/demo/episode.mcap

Prints one line per channel (messages, schema name) and exits 1 on the first message that does not
validate, naming its channel and sequence number.
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path):
    counts = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            s = json.loads(schema.data)
            cls = jsonschema.validators.validator_for(s)
            cls.check_schema(s)
            try:
                cls(s).validate(json.loads(message.data))
            except jsonschema.ValidationError as e:
                print(f"{channel.topic} message {message.sequence}: {e.message} at {list(e.absolute_path)}")
                return 1
            counts.setdefault(channel.topic, [schema.name, 0])[1] += 1
    for topic, (name, n) in sorted(counts.items()):
        print(f"{topic}: {n} messages valid against {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
