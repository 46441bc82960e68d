"""What accuracy costs in time: the fidelity ladder (``ladder``), the study (``study``), its report (``report``)."""
