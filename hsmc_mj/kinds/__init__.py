"""every kind a scenario names with ``type:``: one registry entry (pydantic config + builder) each."""
