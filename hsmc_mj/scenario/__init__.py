"""scenario files: the schema, extends: and --set, building a run, running and judging it, claims over seeds."""
