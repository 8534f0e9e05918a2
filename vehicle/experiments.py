"""The experiments of the paper's AUV runs, the DefaultExperiment of the FMUs that serve them."""
from auv_cosim.fmi.description import Experiment

# the paper's AUV runs (section 6, figs. 11-16): 100 s at h = 1e-3 s; also the DefaultExperiment of the FMUs
# that serve the AUV systems (NpsAuv, OceanCurrent, Reference and the controllers)
AUV_EXPERIMENT = Experiment(start=0.0, stop=100.0, step=1e-3)
