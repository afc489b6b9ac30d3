"""Validates JSON documents against JSON Schemas (draft 2020-12) with the
Python `jsonschema` package (no rotordaq code).

    python validate_json.py SCHEMA JSON... [-- SCHEMA JSON...]...
    python validate_json.py --mcap FILE.mcap...

Each group is a schema followed by the documents it must accept. The schema
itself is checked against the 2020-12 meta-schema first. Prints
`FILE: valid` per document, or every error with its JSON path, and exits
non-zero when any document (or schema) is invalid.

With --mcap, the JSON messages of each recording (schema encoding
`jsonschema`, message encoding `json`) are checked against the schema the
recording embeds for their channel: every message of a topic with at most
MAX_PER_TOPIC of them, else every k-th, evenly spread. Prints
`FILE TOPIC: N messages valid` per topic.
"""

import json
import sys

from jsonschema import Draft202012Validator
from jsonschema.exceptions import SchemaError


def groups(args):
    group = []
    for a in args:
        if a == "--":
            if group:
                yield group
            group = []
        else:
            group.append(a)
    if group:
        yield group


MAX_PER_TOPIC = 500


def check_schema(where, schema):
    try:
        Draft202012Validator.check_schema(schema)
        return True
    except SchemaError as e:
        print(f"{where}: not a valid 2020-12 schema: {e.message}")
        return False


def validate_mcap(paths):
    from mcap.reader import make_reader

    failed = False
    for path in paths:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            counts = summary.statistics.channel_message_counts if summary else {}
            validators, stride, seen, checked = {}, {}, {}, {}
            for schema, channel, message in reader.iter_messages():
                if schema is None or schema.encoding != "jsonschema" or channel.message_encoding != "json":
                    continue
                topic = channel.topic
                if channel.id not in validators:
                    s = json.loads(schema.data)
                    ok = check_schema(f"{path} {topic} ({schema.name})", s)
                    failed |= not ok
                    validators[channel.id] = Draft202012Validator(s) if ok else None
                    n = counts.get(channel.id, 0)
                    stride[channel.id] = max(1, -(-n // MAX_PER_TOPIC))
                k = seen.get(topic, 0)
                seen[topic] = k + 1
                v = validators[channel.id]
                if v is None or k % stride[channel.id]:
                    continue
                errors = list(v.iter_errors(json.loads(message.data)))
                for e in errors[:3]:
                    print(f"{path} {topic} message {k}: invalid at {e.json_path}: {e.message}")
                failed |= bool(errors)
                checked[topic] = checked.get(topic, 0) + (0 if errors else 1)
            for topic in sorted(checked):
                print(f"{path} {topic}: {checked[topic]} messages valid")
    return 1 if failed else 0


def main(args):
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 2
    if args[0] == "--mcap":
        return validate_mcap(args[1:])
    failed = False
    for schema_path, *docs in groups(args):
        with open(schema_path, encoding="utf-8") as f:
            schema = json.load(f)
        if not check_schema(schema_path, schema):
            failed = True
            continue
        validator = Draft202012Validator(schema)
        for doc_path in docs:
            with open(doc_path, encoding="utf-8") as f:
                doc = json.load(f)
            errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.path))
            if errors:
                failed = True
                for e in errors:
                    print(f"{doc_path}: invalid at {e.json_path}: {e.message}")
            else:
                print(f"{doc_path}: valid")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
