"""The `rtod` command and the rig's tools."""
