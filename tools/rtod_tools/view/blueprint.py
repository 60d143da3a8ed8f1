"""The layout a recording opens on: the arena on the left, the time series
stacked on the right, all on the rig_time timeline (one time cursor)."""
from __future__ import annotations


def blueprint():
    import rerun.blueprint as rrb

    series = rrb.Vertical(
        rrb.TimeSeriesView(name="ToF [us]", contents=["/tof/**"]),
        rrb.TimeSeriesView(name="maxHits decisions (1 hit, 0 rejected)", contents=["/maxhits/decisions"]),
        rrb.TimeSeriesView(name="spike rates [Hz]", contents=["/spikes/input_rate_hz", "/spikes/output_rate_hz"]),
        rrb.TimeSeriesView(name="spikes (input 0, output: neuron)",
                           contents=["/spikes/input", "/spikes/output", "/spike_line/pulses"]),
        rrb.TimeSeriesView(name="neuron v [mV]", contents=["/neuron/v"]),
        rrb.TimeSeriesView(name="neuron i [nA]", contents=["/neuron/i"]),
        rrb.StateTimelineView(name="motors", contents=["/motors/state"]),
        rrb.TimeSeriesView(name="links", contents=["/links/**", "/failsafe/**"]),
        rrb.Tabs(rrb.TextLogView(name="console", contents=["/console/**"]),
                 rrb.TextLogView(name="replay", contents=["/replay/**"])),
    )
    arena = rrb.Spatial2DView(name="arena", origin="/world",
                              contents=["/world/**", "- /world/robot/heading_rad", "- /world/sonar/distance_m"])
    return rrb.Blueprint(rrb.Horizontal(arena, series, column_shares=[2, 3]), collapse_panels=True)
