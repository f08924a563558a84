"""scenario files: the schema, extends: and --set, building a run and running it."""
