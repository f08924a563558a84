"""every kind a scenario names with ``type:``: one registry entry (pydantic config + builder) each."""

# the plug-in floor installs the loader of entry-point kinds into the registry it builds on:
# whoever uses a kind of this package gets them
from . import plugins  # noqa: E402,F401
