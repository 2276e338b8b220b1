"""Parses a /metrics body with prometheus_client (Debian python3-prometheus-client), the parser of
the Prometheus project's own Python client, and prints what it read as JSON: each family's type
and every sample as "name{label="value",...}" with the labels sorted by name.

usage: prometheus_client_check.py METRICS_FILE
Exit 0 with the JSON when the text parses; exit 1 with the parser's error otherwise.
"""
import json
import sys

from prometheus_client.parser import text_string_to_metric_families


def main() -> int:
    text = open(sys.argv[1], encoding="utf-8").read()
    types, samples = {}, {}
    try:
        for family in text_string_to_metric_families(text):
            types[family.name] = family.type
            for s in family.samples:
                labels = ",".join(f'{k}="{v}"' for k, v in sorted(s.labels.items()))
                samples[s.name + ("{" + labels + "}" if labels else "")] = s.value
    except Exception as e:  # the parser raises ValueError (and others) on bad text
        print(f"prometheus_client could not parse the text: {e!r}")
        return 1
    print(json.dumps({"types": types, "samples": samples}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
