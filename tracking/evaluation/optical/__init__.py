"""The optical-exoskeleton paper's evaluation (``evaluate optical``): command line
(``command``), the errors of a tracker's history against the optical truth (``errors``),
calibration and the Table 2 datasets through every pipeline (``runs``), the marker-drift
sensitivity (``sensitivity``), the whole study and its summary (``study``), one recording
through the online tracker (``recording``), tables (``report``) and plots (``figures``)."""
