"""Validates every message of an invigorate episode log (MCAP) against the schema its channel
carries, with implementations that are not ours: JSON channels against their JSON Schema with the
reference validator (PyPI `jsonschema`); protobuf channels (Foxglove's well-known schemas) decoded
by `mcap-protobuf-support`, which builds the message classes from the FileDescriptorSet in the log.

    pip install jsonschema mcap mcap-protobuf-support
    python3 tools/schemas/validate_log.py out/demo/episode.mcap

Prints one line per channel (messages, schema name) and exits 1 on the first message that does not
validate or decode, naming its channel and sequence number.
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    counts = {}
    protobuf = DecoderFactory()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema.encoding == "protobuf":
                decode = protobuf.decoder_for(channel.message_encoding, schema)
                try:
                    m = decode(message.data)
                except Exception as e:  # a message that does not decode, whatever the decoder says
                    print(f"{channel.topic} message {message.sequence}: does not decode as {schema.name}: {e}")
                    return 1
                if m.DESCRIPTOR.full_name != schema.name:
                    print(f"{channel.topic}: decoded as {m.DESCRIPTOR.full_name}, not {schema.name}")
                    return 1
            else:
                s = json.loads(schema.data)
                cls = jsonschema.validators.validator_for(s)
                cls.check_schema(s)
                try:
                    cls(s).validate(json.loads(message.data))
                except jsonschema.ValidationError as e:
                    print(f"{channel.topic} message {message.sequence}: {e.message} at {list(e.absolute_path)}")
                    return 1
            counts.setdefault(channel.topic, [schema.name, schema.encoding, 0])[2] += 1
    for topic, (name, encoding, n) in sorted(counts.items()):
        print(f"{topic}: {n} messages valid against {name} ({encoding})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
