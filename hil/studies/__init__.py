"""Many runs at once and their reports: parameter sweeps (:mod:`~hil.studies.sweep`), the
paper's reproduction (:mod:`~hil.studies.paper`), the fault catalogue
(:mod:`~hil.studies.fault_report`) and the frame fuzzer (:mod:`~hil.studies.fuzz`). Each
builds :class:`~hil.spec.RunSpec` s and hands them to the runners of :mod:`hil.rig`."""
