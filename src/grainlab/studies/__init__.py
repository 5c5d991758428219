"""Studies made of many runs: sweeps on Dask, the paper's figures, calibration and validation against lab
curves, HTML reports, and the engine benchmark."""
