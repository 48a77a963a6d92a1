"""Reading what a run left: KPIs of a trace (:mod:`~hil.analysis.kpi`), a CAN log decoded
with the DBC and its statistics (:mod:`~hil.analysis.decode`), and plots
(:mod:`~hil.analysis.plot`). Read-only: nothing here runs the rig."""
