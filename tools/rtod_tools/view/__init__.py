"""See a run: Rerun recordings of a rig run and the `rtod view` command
(docs/view.md). `record` turns a finished run into a recording; `blueprint`
is the layout it opens on; `cli` opens a saved one."""
