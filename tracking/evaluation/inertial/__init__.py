"""The inertial-robotic paper's evaluation on the virtual patient (``evaluate inertial``):
command line (``command``), opening sessions (``sessions``), running the tracker variants
(``runs``), aggregation into the paper's figures (``summary``), tables and CSV files
(``report``) and plots (``figures``)."""
