"""The NPS AUV II at the bottom of the project: its data (nps_auv2), its linearised planes (planes), the
paper's surfaces and gains (paper_gains) and experiments (experiments). Imports nothing else of the project
but the FMI description's Experiment."""
