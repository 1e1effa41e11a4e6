"""ROS-free numerical core of the Colpitts master-slave synchronisation.

One module per idea: ``model`` (the oscillator, eqs. 1-3), ``gains`` (the
admissible set), ``control`` (the backstepping law of section 3, step 3),
``stepper`` (one sampled-data RK4 step), ``scenario`` (what is simulated),
``conditions`` (the loop's transport delay, slave mismatch and measurement
noise), ``simulate`` (the per-candidate reference path), ``cost`` (TSS, eq. 14),
``batch`` (TSS of a whole population in one call, under one or several
scenarios), ``robust`` (the mean or worst TSS over a set of conditions, a
robust tuning objective), ``margin`` (the delay margin), ``closed_form`` (the
continuous-time TSS of the linear error dynamics) and ``run_record`` (a run as
the graph published it: enable step, timelines, TSS after enabling, for the
launcher's summary and the analysis alike). The ROS nodes, the tuner and the
analysis all import these; none keeps a copy.
"""
