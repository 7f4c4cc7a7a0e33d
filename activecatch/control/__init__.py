"""Controllers of the eyes and the arm (thesis 3.1, 4.5).

``feg_dynamics``: the FEG's rigid-body model and its linear parameterisation
(eqs. 3.1-3.5, 3.11-3.15). ``feg_controllers``: PD, PID, feed-forward and
Slotine-Li adaptive controllers of the FEG joints (eqs. 3.6-3.16).
"""
