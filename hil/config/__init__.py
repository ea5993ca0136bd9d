"""The configuration tree: YAML loading, ``--set`` overrides, the typed schema and the scenario."""
